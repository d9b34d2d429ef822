#pragma once

#include <gtest/gtest.h>

#include "ir/support.h"

namespace glider::testing {

template <typename Fn>
std::string expect_user_error(Fn&& fn, std::initializer_list<const char*> parts) {
  try {
    fn();
  } catch (const UserError& e) {
    const std::string msg = e.what();
    for (const char* p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "message lacks \"" << p << "\": " << msg;
    return msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected a UserError, got another exception: " << e.what();
    return e.what();
  }
  ADD_FAILURE() << "expected a UserError, nothing was thrown";
  return {};
}

}  // namespace glider::testing
