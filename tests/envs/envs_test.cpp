// Tests of the training environments: rules, determinism, renderers, oracles.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <set>

#include "models/envs/boxroom.h"
#include "models/envs/drone.h"
#include "models/envs/gotodoor.h"
#include "models/envs/rng.h"
#include "models/envs/vec_env.h"

namespace glider::envs {
namespace {

EnvOptions no_render() {
  EnvOptions o;
  o.render = false;
  return o;
}

// A free cell next to the target door, and the direction that faces the door from it.
void next_to_target(const GoToDoor& env, int& x, int& y, int& dir) {
  const auto d = env.door(env.target_door());
  const int dx[4] = {1, 0, -1, 0}, dy[4] = {0, 1, 0, -1};
  for (dir = 0; dir < 4; ++dir) {
    x = d[0] - dx[dir];
    y = d[1] - dy[dir];
    if (x > 0 && y > 0 && x < env.room_width() - 1 && y < env.room_height() - 1) return;
  }
  FAIL() << "no interior cell next to the target door";
}

// The checksum of raw observation bytes shaped like `like`.
uint64_t fnv_of(const uint8_t* p, size_t n, const Image& like) {
  Image im = like;
  im.pixels.assign(p, p + n);
  return checksum(im);
}

// ---- instructions ----

TEST(EnvInstructions, TokenizeAndSplitsAreDisjoint) {
  for (const InstructionSet* set : {&gotodoor_instructions(), &boxroom_instructions(), &drone_instructions()}) {
    const auto train = set->enumerate(InstructionSplit::Train), held = set->enumerate(InstructionSplit::Heldout);
    EXPECT_FALSE(train.empty());
    EXPECT_FALSE(held.empty());
    for (const std::string& h : held) EXPECT_EQ(std::count(train.begin(), train.end(), h), 0) << h;
    for (const std::string& t : train) {
      const auto tokens = set->tokenize(t);
      EXPECT_LE(static_cast<int>(tokens.size()), set->max_tokens());
      std::string back;
      for (int k : tokens) back += (back.empty() ? "" : " ") + set->vocabulary()[k];
      EXPECT_EQ(back, t);
    }
    EXPECT_EQ(set->vocabulary()[0], "<pad>");
  }
  const Instruction i = drone_instructions().make(InstructionSplit::Train, 1, 0);
  EXPECT_EQ(i.text, "aviate towards the red sphere");
  EXPECT_EQ(i.index, 1 * 4 + 0);
  try {
    drone_instructions().tokenize("fly to the purple sphere");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown word \"purple\""), std::string::npos) << e.what();
  }
}

TEST(EnvInstructions, NovelInstructionsChangeMoreThanFillersAndMapUnknownWordsToZero) {
  for (const InstructionSet* set : {&gotodoor_instructions(), &boxroom_instructions(), &drone_instructions()}) {
    const auto train = set->enumerate(InstructionSplit::Train), held = set->enumerate(InstructionSplit::Heldout);
    const auto novel = set->enumerate(InstructionSplit::Novel);
    ASSERT_FALSE(novel.empty());
    int unknown = 0, words = 0;
    for (size_t k = 0; k < novel.size(); ++k) {
      EXPECT_EQ(std::count(train.begin(), train.end(), novel[k]), 0) << novel[k];
      EXPECT_EQ(std::count(held.begin(), held.end(), novel[k]), 0) << novel[k];
      const Instruction& ins = set->make(InstructionSplit::Novel, static_cast<int>(k / set->colors().size()),
                                         static_cast<int>(k % set->colors().size()));
      EXPECT_EQ(ins.text, novel[k]);
      // The colour word is always known (it names the target); most others are not.
      const int color_id = set->tokenize(set->colors()[static_cast<size_t>(ins.target)])[0];
      EXPECT_EQ(std::count(ins.tokens.begin(), ins.tokens.end(), color_id), 1) << ins.text;
      unknown += static_cast<int>(std::count(ins.tokens.begin(), ins.tokens.end(), 0));
      words += static_cast<int>(ins.tokens.size());
    }
    EXPECT_GT(unknown * 2, words - static_cast<int>(novel.size())) << "novel instructions should be mostly new words";
  }
  EXPECT_EQ(drone_instructions().tokenize_lenient("the red ball: head there"),
            (std::vector<int>{drone_instructions().tokenize("the")[0], drone_instructions().tokenize("red")[0], 0,
                              drone_instructions().tokenize("head")[0], 0}));
  EXPECT_STREQ(split_name(InstructionSplit::Novel), "novel");
}

TEST(EnvRng, UniformIntCoversRangeAndIsSeeded) {
  Rng a(7), b(7), c(8);
  std::set<int> seen;
  bool differ = false;
  for (int i = 0; i < 1000; ++i) {
    const int x = a.uniform_int(-2, 3);
    EXPECT_EQ(x, b.uniform_int(-2, 3));
    differ |= x != c.uniform_int(-2, 3);
    seen.insert(x);
  }
  EXPECT_EQ(seen, (std::set<int>{-2, -1, 0, 1, 2}));
  EXPECT_TRUE(differ);
}

// ---- gotodoor ----

TEST(GoToDoor, LayoutFollowsMinigridRules) {
  for (int size = 5; size <= 8; ++size) {
    EnvOptions o = no_render();
    o.grid_size = size;
    GoToDoor env(o);
    for (uint64_t seed = 0; seed < 300; ++seed) {
      env.reset(seed);
      const int w = env.room_width(), h = env.room_height();
      ASSERT_GE(w, 5);
      ASSERT_LE(w, size);
      ASSERT_GE(h, 5);
      ASSERT_LE(h, size);
      std::set<int> colors;
      for (int i = 0; i < 4; ++i) {
        const auto d = env.door(i);
        const bool horizontal = i < 2;
        const int along = horizontal ? d[0] : d[1], len = horizontal ? w : h;
        EXPECT_GE(along, 2);  // never in a corner or next to one
        EXPECT_LE(along, len - 3);
        EXPECT_EQ(env.cell(d[0], d[1]).object, GoToDoor::Door);
        EXPECT_EQ(env.cell(d[0], d[1]).state, 1);  // closed
        colors.insert(env.door_color(i));
      }
      EXPECT_EQ(colors.size(), 4u);
      EXPECT_GT(env.agent_x(), 0);
      EXPECT_LT(env.agent_x(), w - 1);
      EXPECT_GT(env.agent_y(), 0);
      EXPECT_LT(env.agent_y(), h - 1);
      const std::string color = gotodoor_instructions().colors()[env.door_color(env.target_door())];
      EXPECT_NE(env.instruction().text.find(color + " door"), std::string::npos);
      EXPECT_EQ(env.instruction().target, env.door_color(env.target_door()));
    }
  }
}

TEST(GoToDoor, DoneNextToTargetSucceedsWithPaperReward) {
  GoToDoor env(no_render());
  env.reset(3);
  int x, y, dir;
  next_to_target(env, x, y, dir);
  env.set_agent(x, y, (dir + 1) % 4);  // facing does not matter, only adjacency
  env.step(GoToDoor::Left);
  const StepResult r = env.step(GoToDoor::Done);
  EXPECT_TRUE(r.success);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_FLOAT_EQ(r.reward, 1.0f - 0.2f * 2 / 128);
}

TEST(GoToDoor, MinigridRewardFormula) {
  EnvOptions o = no_render();
  o.reward = RewardFormula::Minigrid;
  GoToDoor env(o);
  env.reset(5);
  int x, y, dir;
  next_to_target(env, x, y, dir);
  env.set_agent(x, y, dir);
  EXPECT_FLOAT_EQ(env.step(GoToDoor::Done).reward, 1.0f - 0.9f * 1 / 128);
}

TEST(GoToDoor, DoneAwayFromTargetEndsWithZero) {
  GoToDoor env(no_render());
  for (uint64_t seed = 0; seed < 50; ++seed) {
    env.reset(seed);
    // Any interior cell not 4-adjacent to the target, diagonal neighbours included.
    for (int y = 1; y < env.room_height() - 1; ++y)
      for (int x = 1; x < env.room_width() - 1; ++x) {
        if (env.next_to_target(x, y)) continue;
        env.reset(seed);
        env.set_agent(x, y, 0);
        const StepResult r = env.step(GoToDoor::Done);
        EXPECT_TRUE(r.terminated);
        EXPECT_FALSE(r.success);
        EXPECT_EQ(r.reward, 0.0f);
      }
  }
}

TEST(GoToDoor, WallsAndClosedDoorsBlockForward) {
  GoToDoor env(no_render());
  env.reset(11);
  // Facing the top wall from row 1, at a column without a door.
  const int door_x = env.door(0)[0];
  const int x = door_x == 1 ? 2 : 1;
  env.set_agent(x, 1, 3);
  env.step(GoToDoor::Forward);
  EXPECT_EQ(env.agent_x(), x);
  EXPECT_EQ(env.agent_y(), 1);
  // Facing the closed top door.
  env.set_agent(door_x, 1, 3);
  env.step(GoToDoor::Forward);
  EXPECT_EQ(env.agent_y(), 1);
  // Pickup and drop change nothing; forward into free space moves.
  env.step(GoToDoor::Pickup);
  env.step(GoToDoor::Drop);
  env.set_agent(door_x, 1, 1);
  env.step(GoToDoor::Forward);
  EXPECT_EQ(env.agent_y(), 2);
}

TEST(GoToDoor, ToggleEndsWithZeroAndOpensTheDoor) {
  GoToDoor env(no_render());
  env.reset(2);
  const auto d = env.door(env.target_door());
  int x, y, dir;
  next_to_target(env, x, y, dir);
  env.set_agent(x, y, dir);
  const StepResult r = env.step(GoToDoor::Toggle);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.reward, 0.0f);
  EXPECT_EQ(env.cell(d[0], d[1]).state, 0);
  EXPECT_THROW(env.step(GoToDoor::Left), std::logic_error);  // the episode is over
}

TEST(GoToDoor, TruncatesAtStepLimit) {
  GoToDoor env(no_render());
  env.reset(1);
  for (int i = 1; i < 128; ++i) {
    const StepResult r = env.step(GoToDoor::Left);
    ASSERT_FALSE(r.truncated) << i;
    ASSERT_FALSE(r.terminated);
  }
  const StepResult last = env.step(GoToDoor::Left);
  EXPECT_TRUE(last.truncated);
  EXPECT_FALSE(last.terminated);
  EXPECT_EQ(last.reward, 0.0f);
  EXPECT_THROW(env.step(GoToDoor::Left), std::logic_error);
  EXPECT_THROW(env.step(7), std::invalid_argument);
}

TEST(GoToDoor, SymbolicViewIsEgocentric) {
  EnvOptions o;
  o.symbolic = true;
  GoToDoor env(o);
  env.reset(4);
  const auto d = env.door(0);  // the top door
  env.set_agent(d[0], 2, 3);   // two cells below it, facing north
  const Image& obs = env.observation();
  ASSERT_EQ(obs.width, 7);
  ASSERT_EQ(obs.channels, 3);
  auto cell = [&](int vx, int vy) { return obs.at(vx, vy); };
  EXPECT_EQ(cell(3, 6)[0], GoToDoor::Empty);  // the agent's own cell
  EXPECT_EQ(cell(3, 5)[0], GoToDoor::Empty);  // the cell ahead
  EXPECT_EQ(cell(3, 4)[0], GoToDoor::Door);   // the door two ahead
  EXPECT_EQ(cell(3, 4)[1], env.door_color(0));
  EXPECT_EQ(cell(3, 4)[2], 1);
  EXPECT_EQ(cell(3, 0)[0], GoToDoor::Wall);   // off the grid reads as wall
  // Turning right (to face east), the door is now on the agent's left: view column 1.
  env.step(GoToDoor::Right);
  EXPECT_EQ(cell(1, 6)[0], GoToDoor::Door);
}

TEST(GoToDoor, BadOptionsAreClearErrors) {
  EnvOptions o;
  o.grid_size = 9;
  EXPECT_THROW(GoToDoor{o}, std::invalid_argument);
  o = {};
  o.width = o.height = 60;
  try {
    GoToDoor env(o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("multiple of 7"), std::string::npos);
  }
  EXPECT_THROW(make_env("minigrid"), std::invalid_argument);
}

// ---- boxroom ----

TEST(BoxRoom, NearRuleDecidesSuccess) {
  BoxRoom env(no_render());
  env.reset(9);
  const Solid& t = env.box(env.target_box());
  const float threshold = BoxRoom::box_radius() + BoxRoom::kAgentRadius + BoxRoom::kNearMargin;
  // Find a free direction from the target box, then place the agent facing it just outside
  // the near radius: one forward step brings it inside.
  for (int k = 0; k < 16; ++k) {
    const float a = k * 0.3927f;
    const float d = threshold + BoxRoom::kForwardStep * 0.5f;
    const float x = t.cx + d * std::cos(a), y = t.cy + d * std::sin(a);
    if (!env.set_agent(x, y, a + 3.14159265f)) continue;
    if (env.near_box(0) || env.near_box(1)) continue;
    const StepResult r = env.step(BoxRoom::Forward);
    EXPECT_TRUE(r.success);
    EXPECT_TRUE(r.terminated);
    EXPECT_NEAR(r.reward, 1.0f - 0.2f * 1 / 150, 1e-6);
    return;
  }
  FAIL() << "no free approach found";
}

TEST(BoxRoom, WrongBoxEndsWithZero) {
  BoxRoom env(no_render());
  env.reset(10);
  const Solid& o = env.box(1 - env.target_box());
  const float threshold = BoxRoom::box_radius() + BoxRoom::kAgentRadius + BoxRoom::kNearMargin;
  for (int k = 0; k < 16; ++k) {
    const float a = k * 0.3927f, d = threshold + BoxRoom::kForwardStep * 0.5f;
    if (!env.set_agent(o.cx + d * std::cos(a), o.cy + d * std::sin(a), a + 3.14159265f)) continue;
    if (env.near_box(0) || env.near_box(1)) continue;
    const StepResult r = env.step(BoxRoom::Forward);
    EXPECT_FALSE(r.success);
    EXPECT_TRUE(r.terminated);
    EXPECT_EQ(r.reward, 0.0f);
    return;
  }
  FAIL() << "no free approach found";
}

TEST(BoxRoom, WallsBlockAndTurnsAreFifteenDegrees) {
  BoxRoom env(no_render());
  env.reset(12);
  // Find a spot next to the west wall, facing it.
  for (float y = 0.6f; y < BoxRoom::kRoom - 0.6f; y += 0.2f) {
    if (!env.set_agent(BoxRoom::kAgentRadius + 0.05f, y, 3.14159265f)) continue;
    if (env.near_box(0) || env.near_box(1)) continue;
    env.step(BoxRoom::Forward);
    EXPECT_NEAR(env.agent_x(), BoxRoom::kAgentRadius + 0.05f, 1e-6);
    const float yaw = env.agent_yaw();
    env.step(BoxRoom::TurnLeft);
    EXPECT_NEAR(std::remainder(env.agent_yaw() - yaw, 6.2831853f), 0.2617994f, 1e-5);
    env.step(BoxRoom::TurnRight);
    env.step(BoxRoom::TurnRight);
    EXPECT_NEAR(std::remainder(env.agent_yaw() - yaw, 6.2831853f), -0.2617994f, 1e-5);
    return;
  }
  FAIL();
}

// ---- drone ----

TEST(Drone, FirstOrderDynamics) {
  Drone env(no_render(), false);
  env.reset(1);
  Drone::State s = env.state();
  s.x = s.y = 5;  // may touch a sphere: only the dynamics are checked before that
  s.z = 1.5f;
  s.v_forward = s.v_up = s.yaw_rate = 0;
  env.set_state(s);
  env.step(Drone::Fast);
  // Velocity after one 0.2 s step from rest, time constant 0.25 s, 4 sub-steps.
  EXPECT_NEAR(env.state().v_forward, 2.0f * (1 - std::exp(-0.2f / 0.25f)), 1e-4);
  EXPECT_NEAR(env.state().z, 1.5f, 1e-6);
}

TEST(Drone, CollisionsEndTheEpisodeWithZero) {
  for (bool obstacles : {false, true}) {
    Drone env(no_render(), obstacles);
    env.reset(3);
    // Against the east wall.
    Drone::State s = env.state();
    s.x = Drone::kArena - Drone::kBodyRadius - 0.05f;
    s.y = 5;
    s.z = 2.8f - 0.01f;
    s.yaw = 0;
    s.v_forward = 1;
    env.set_state(s);
    StepResult r = env.step(Drone::Fast);
    EXPECT_TRUE(r.terminated);
    EXPECT_FALSE(r.success);
    EXPECT_EQ(r.reward, 0.0f);
    // Into the floor.
    env.reset(3);
    s = env.state();
    s.z = Drone::kBodyRadius + 0.02f;
    s.v_up = -0.5f;
    env.set_state(s);
    bool ended = false;
    for (int i = 0; i < 3 && !ended; ++i) {
      r = env.step(Drone::Down);
      ended = r.terminated;
    }
    EXPECT_TRUE(ended);
    EXPECT_FALSE(r.success);
    EXPECT_EQ(env.contact(env.state().x, env.state().y, env.state().z), 0);
    if (obstacles) {
      ASSERT_FALSE(env.obstacles().empty());
      const Solid& o = env.obstacles()[0];
      EXPECT_EQ(env.contact(o.cx, o.cy, 0.5f), 1);
    }
    // A distractor sphere counts as a collision; the target does not.
    for (int i = 0; i < 3; ++i) {
      const Sphere& sp = env.spheres()[i];
      EXPECT_EQ(env.contact(sp.x, sp.y, sp.z), i == env.target_sphere() ? -1 : 2);
    }
  }
}

// Puts the drone 0.05 m outside the success distance of sphere `o`, flying at it.
void approach(Drone& env, const Sphere& o) {
  Drone::State s = env.state();
  s.x = o.x - (Drone::kSuccessDistance + 0.05f);
  s.y = o.y;
  s.z = o.z;
  s.yaw = 0;
  s.v_forward = 0.5f;
  env.set_state(s);
}

TEST(Drone, SuccessWithinRadiusOfTarget) {
  Drone env(no_render(), false);
  env.reset(6);
  approach(env, env.spheres()[env.target_sphere()]);
  if (env.contact(env.state().x, env.state().y, env.state().z) >= 0) GTEST_SKIP() << "layout puts a wall there";
  const StepResult r = env.step(Drone::Slow);
  EXPECT_TRUE(r.success);
  EXPECT_NEAR(r.reward, 1.0f - 0.2f / 200, 1e-6);
}

// A distractor ends the episode as near as the target succeeds (0.7 m), not only on contact
// (0.45 m): with contact alone a policy blind to the instruction visited the spheres in turn
// and scored 63% where chance is 33%.
TEST(Drone, NearingADistractorEndsWithZero) {
  Drone env(no_render(), false);
  env.reset(6);
  const Sphere& o = env.spheres()[(env.target_sphere() + 1) % 3];
  approach(env, o);
  if (env.contact(env.state().x, env.state().y, env.state().z) >= 0) GTEST_SKIP() << "layout puts a wall there";
  const float gap = Drone::kSuccessDistance - Drone::kSphereRadius - Drone::kBodyRadius;
  EXPECT_GT(gap, 0.2f);
  EXPECT_EQ(env.contact(o.x - (Drone::kSuccessDistance - 0.05f), o.y, o.z), 2);  // inside 0.7 m, outside contact
  const StepResult r = env.step(Drone::Slow);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.reward, 0.0f);
  ASSERT_NE(r.ended_by, nullptr);
  EXPECT_STREQ(r.ended_by, "distractor");
}

TEST(Drone, HoverTruncatesAt200) {
  Drone env(no_render(), true);
  env.reset(8);
  StepResult r;
  for (int i = 0; i < 200; ++i) {
    r = env.step(Drone::Hover);
    ASSERT_FALSE(r.terminated) << "hovering at the start pose collided at step " << i + 1;
    if (i < 199) {
      ASSERT_FALSE(r.truncated);
    }
  }
  EXPECT_TRUE(r.truncated);
}

TEST(Drone, ObstaclesKeepClearOfStartAndSpheres) {
  Drone env(no_render(), true);
  for (uint64_t seed = 0; seed < 200; ++seed) {
    env.reset(seed);
    ASSERT_GE(env.obstacles().size(), 1u);
    EXPECT_EQ(env.contact(env.state().x, env.state().y, env.state().z), -1);
  }
}

// ---- every environment ----

struct Variant {
  const char* name;
  int width, height;
};

class EveryEnv : public ::testing::TestWithParam<const char*> {};

TEST_P(EveryEnv, SameSeedSameEpisode) {
  EnvOptions o;
  if (std::string(GetParam()) != "gotodoor") o.width = 64, o.height = 48;
  auto a = make_env(GetParam(), o), b = make_env(GetParam(), o);
  a->reset(42);
  b->reset(42);
  EXPECT_EQ(a->instruction().text, b->instruction().text);
  Rng actions(1);
  for (int i = 0; i < 60; ++i) {
    ASSERT_EQ(checksum(a->observation()), checksum(b->observation())) << "step " << i;
    const int act = a->oracle_action();
    const StepResult ra = a->step(act), rb = b->step(act);
    ASSERT_EQ(ra.reward, rb.reward);
    if (ra.terminated || ra.truncated) break;
  }
  // Different seeds give different episodes.
  std::set<uint64_t> frames;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    a->reset(seed);
    frames.insert(checksum(a->observation()));
  }
  EXPECT_GT(frames.size(), 15u);
}

TEST_P(EveryEnv, OracleSolvesAtLeast99PercentOf1000Episodes) {
  auto env = make_env(GetParam(), no_render());
  int successes = 0, steps = 0;
  for (uint64_t seed = 0; seed < 1000; ++seed) {
    env->reset(derive_seed(2026, 0, seed));
    for (;;) {
      const StepResult r = env->step(env->oracle_action());
      if (r.terminated || r.truncated) {
        successes += r.success;
        steps += env->step_count();
        break;
      }
    }
  }
  std::printf("%s oracle: %d / 1000 successes, mean episode length %.1f steps\n", GetParam(), successes,
              steps / 1000.0);
  EXPECT_GE(successes, 990);
}

TEST_P(EveryEnv, VecEnvAutoResetsWithDerivedSeeds) {
  EnvOptions o;
  if (std::string(GetParam()) != "gotodoor") o.width = 32, o.height = 24;
  VecEnv vec(GetParam(), 3, o, 77);
  std::vector<int> actions(3);
  int finished = 0;
  for (int step = 0; step < 400 && finished < 4; ++step) {
    for (int i = 0; i < 3; ++i) actions[i] = vec.env(i).oracle_action();
    vec.step(actions.data());
    for (int i = 0; i < 3; ++i) {
      if (!vec.terminated()[i] && !vec.truncated()[i]) continue;
      ++finished;
      // The arrays now hold the next episode's start: compare with a fresh environment.
      auto fresh = make_env(GetParam(), o);
      int episodes = 0;
      for (const EpisodeStats& e : vec.finished()) episodes += e.env == i;
      fresh->reset(derive_seed(77, i, episodes));
      EXPECT_EQ(fresh->instruction().index, vec.instruction_index()[i]);
      EXPECT_EQ(checksum(fresh->observation()),
                fnv_of(vec.observations() + i * vec.obs_size(), vec.obs_size(), fresh->observation()));
      EXPECT_EQ(static_cast<int>(fresh->instruction().tokens.size()), vec.token_counts()[i]);
    }
  }
  EXPECT_GE(finished, 4);
  for (const EpisodeStats& e : vec.finished()) EXPECT_EQ(e.success, e.episode_return > 0);
}

TEST_P(EveryEnv, VecEnvRestoreReplaysToTheSamePosition) {
  // A batch stepped with random actions, its position taken mid-episode, restored into a
  // fresh batch by replay: both then hold the same observations and continue identically.
  EnvOptions o;
  if (std::string(GetParam()) != "gotodoor") o.width = 32, o.height = 24;
  const int n = 3;
  VecEnv a(GetParam(), n, o, 91);
  Rng pick(5);
  std::vector<int> actions(n);
  const int num_actions = static_cast<int>(a.info().action_names.size());
  auto random_step = [&](VecEnv& v) {
    for (int i = 0; i < n; ++i) actions[i] = pick.uniform_int(0, num_actions);
    v.step(actions.data());
  };
  for (int step = 0; step < 137; ++step) random_step(a);  // not a multiple of any step limit
  const VecEnvPosition pos = a.position();
  ASSERT_EQ(pos.episode.size(), static_cast<size_t>(n));
  size_t replayed = 0;
  for (const auto& acts : pos.actions) replayed += acts.size();
  EXPECT_GT(replayed, 0u) << "no episode in flight: nothing to replay";
  VecEnv b(GetParam(), n, o, 91);
  b.restore(pos);
  EXPECT_TRUE(b.finished().empty());
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(b.position().episode[i], pos.episode[i]);
    EXPECT_EQ(b.position().actions[i], pos.actions[i]);
    EXPECT_EQ(b.instruction_index()[i], a.instruction_index()[i]);
  }
  ASSERT_EQ(0, std::memcmp(a.observations(), b.observations(), n * a.obs_size()));
  a.clear_finished();
  const Rng saved = pick;
  for (int step = 0; step < 100; ++step) random_step(a);
  pick = saved;
  for (int step = 0; step < 100; ++step) random_step(b);
  ASSERT_EQ(0, std::memcmp(a.observations(), b.observations(), n * a.obs_size()));
  ASSERT_EQ(a.finished().size(), b.finished().size());
  for (size_t k = 0; k < a.finished().size(); ++k) {
    EXPECT_EQ(a.finished()[k].env, b.finished()[k].env);
    EXPECT_EQ(a.finished()[k].length, b.finished()[k].length);
    EXPECT_EQ(a.finished()[k].episode_return, b.finished()[k].episode_return);  // returns replayed too
    EXPECT_EQ(a.finished()[k].success, b.finished()[k].success);
  }
  // A position that does not fit is refused, not replayed into nonsense.
  VecEnv c(GetParam(), n + 1, o, 91);
  EXPECT_THROW(c.restore(pos), std::invalid_argument);
}

// Golden checksums of each renderer: the observation after a few oracle steps from a fixed
// seed. A change of the renderer or of an episode's draw changes them; look at the frames
// (`glider-rl render`) and, when the change is intended, update the values printed here.
TEST(EnvRenderers, GoldenChecksums) {
  struct Case {
    const char* env;
    int width, height;
    bool randomize;
    uint64_t expected;
  };
  const Case cases[] = {
      {"gotodoor", 56, 56, false, 0x1ac6448b601a1f84ull},
      {"boxroom", 80, 60, false, 0x0411bd9b72c6de64ull},
      {"boxroom", 80, 60, true, 0x54c8281d92a0810dull},
      {"drone", 64, 48, false, 0x7261b1f2dffd5c12ull},
      {"drone-obstacles", 324, 244, false, 0x3d2db583ad41f49cull},
      {"drone-obstacles", 64, 48, true, 0xe11bc71a2c117d06ull},
  };
  bool all = true;
  for (const Case& c : cases) {
    EnvOptions o;
    o.width = c.width;
    o.height = c.height;
    o.domain_randomization = c.randomize;
    auto env = make_env(c.env, o);
    env->reset(1);
    for (int i = 0; i < 5; ++i) env->step(env->oracle_action());
    const uint64_t got = checksum(env->observation());
    if (got != c.expected) {
      all = false;
      std::printf("  {\"%s\", %d, %d, %s, 0x%016llxull},\n", c.env, c.width, c.height, c.randomize ? "true" : "false",
                  static_cast<unsigned long long>(got));
    }
  }
  EXPECT_TRUE(all) << "renderer output changed; if intended, paste the printed lines into this test";
}

// drone-relations: a third of the instructions name the target by height, and then the
// target is the highest (lowest) sphere by at least 0.5 m; the others name its colour.
TEST(DroneRelations, HeightInstructionsNameTheHighestOrLowestSphere) {
  EnvOptions o;
  o.render = false;
  Drone env(o, false, true);
  const auto& colors = env.info().instructions->colors();
  ASSERT_EQ(colors.size(), 6u);
  int by_height = 0, by_color = 0;
  for (uint64_t seed = 0; seed < 600; ++seed) {
    env.reset(seed);
    const std::string& text = env.instruction().text;
    const auto& sp = env.spheres();
    const int t = env.target_sphere();
    if (text.find("highest") != std::string::npos || text.find("lowest") != std::string::npos) {
      ++by_height;
      const bool highest = text.find("highest") != std::string::npos;
      for (int i = 0; i < 3; ++i)
        if (i != t) {
          EXPECT_GE(highest ? sp[t].z - sp[i].z : sp[i].z - sp[t].z, 0.5f) << "seed " << seed << ": " << text;
        }
      EXPECT_EQ(env.instruction().target, highest ? 4 : 5);
    } else {
      ++by_color;
      EXPECT_NE(text.find(colors[env.target_color()]), std::string::npos) << "seed " << seed << ": " << text;
    }
  }
  EXPECT_GT(by_height, 150);  // a third of 600
  EXPECT_LT(by_height, 250);
  // The plain drone arena is unchanged: never a height word.
  Drone plain(o, false);
  for (uint64_t seed = 0; seed < 100; ++seed) {
    plain.reset(seed);
    EXPECT_EQ(plain.instruction().text.find("est "), std::string::npos) << plain.instruction().text;
  }
}

// Domain randomisation's camera: noise that is the same for the same episode and step
// (a replay renders the same frames), that leaves the dynamics alone (the same states with
// rendering off), and that is there (frames differ from the same scene rendered clean).
TEST(EnvDomainRandomization, CameraNoiseIsReproducibleAndLeavesTheDynamicsAlone) {
  for (const char* name : {"drone", "drone-obstacles"}) {
    EnvOptions o;
    o.width = 64;
    o.height = 48;
    o.domain_randomization = true;
    auto a = make_env(name, o), b = make_env(name, o);
    EnvOptions dark = o;
    dark.render = false;
    auto c = make_env(name, dark);
    a->reset(11);
    b->reset(11);
    c->reset(11);
    for (int i = 0; i < 6; ++i) {
      const int act = a->oracle_action();
      EXPECT_EQ(c->oracle_action(), act) << name;
      a->step(act);
      b->step(act);
      c->step(act);
      EXPECT_EQ(a->observation().pixels, b->observation().pixels) << name << " step " << i;
    }
    const auto& sa = static_cast<Drone&>(*a).state();
    const auto& sc = static_cast<Drone&>(*c).state();
    EXPECT_EQ(sa.x, sc.x) << name;
    EXPECT_EQ(sa.yaw, sc.yaw) << name;
    // Two frames of the same pose differ (the noise is per frame), by a few levels on average.
    auto d = make_env(name, o);
    d->reset(11);
    const std::vector<uint8_t> f0 = d->observation().pixels;
    d->step(Drone::Hover);
    const std::vector<uint8_t>& f1 = d->observation().pixels;
    double diff = 0;
    for (size_t i = 0; i < f0.size(); ++i) diff += std::abs(int(f0[i]) - int(f1[i]));
    diff /= static_cast<double>(f0.size());
    EXPECT_GT(diff, 0.5) << name << ": consecutive hovering frames should differ by the camera's noise";
    EXPECT_LT(diff, 40.0) << name;
  }
}

// A share of the batch randomised (--randomized-fraction): spread evenly by batch index,
// the same environments whichever slice a data-parallel rank steps, and each renders what a
// lone environment made with or without randomisation renders for the same seed.
TEST(EnvDomainRandomization, AFractionOfTheBatchIsRandomised) {
  EnvOptions o;
  o.width = 32;
  o.height = 24;
  o.domain_randomization = true;
  VecEnv half("drone", 8, o, 5, 0, 0.5), upper("drone", 4, o, 5, 4, 0.5), quarter("drone", 8, o, 5, 0, 0.25);
  int n_half = 0, n_quarter = 0;
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(half.randomized(i), i % 2 == 1) << i;
    EXPECT_EQ(quarter.randomized(i), i % 4 == 3) << i;
    n_half += half.randomized(i);
    n_quarter += quarter.randomized(i);
  }
  EXPECT_EQ(n_half, 4);
  EXPECT_EQ(n_quarter, 2);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(upper.randomized(i), half.randomized(4 + i)) << i;
    EXPECT_EQ(std::vector<uint8_t>(upper.observations() + i * upper.obs_size(),
                                   upper.observations() + (i + 1) * upper.obs_size()),
              std::vector<uint8_t>(half.observations() + (4 + i) * half.obs_size(),
                                   half.observations() + (5 + i) * half.obs_size()))
        << "batch environment " << 4 + i;
  }
  EnvOptions plain = o;
  plain.domain_randomization = false;
  auto dr = make_env("drone", o), clean = make_env("drone", plain);
  for (int i = 0; i < 2; ++i) {
    Env& ref = i == 1 ? *dr : *clean;
    ref.reset(derive_seed(5, i, 0));
    EXPECT_EQ(ref.observation().pixels,
              std::vector<uint8_t>(half.observations() + i * half.obs_size(),
                                   half.observations() + (i + 1) * half.obs_size()))
        << "environment " << i << " should render " << (i == 1 ? "randomised" : "plain");
  }
  VecEnv all("drone", 4, o, 5);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(all.randomized(i));  // the default: every environment
  EXPECT_THROW(VecEnv("drone", 4, o, 5, 0, 1.5), std::invalid_argument);
}

// A pitched camera (the vertical shear) moves the horizon: pitched up, more rows of sky.
TEST(EnvRenderers, PitchMovesTheHorizon) {
  Scene sc;
  sc.x0 = 0;
  sc.y0 = 0;
  sc.x1 = 100;
  sc.y1 = 100;
  sc.wall_height = 0.0f;  // no walls to speak of: floor and sky
  sc.ceiling = false;
  sc.floor_a = sc.floor_b = sc.wall = sc.wall_stripe = {70, 110, 60};  // green below the horizon, blue sky above
  Renderer r;
  Image img;
  img.resize(32, 48, 3);
  auto floor_rows = [&](float pitch) {
    Camera cam;
    cam.x = 50;
    cam.y = 50;
    cam.z = 1;
    cam.pitch = pitch;
    r.render(sc, cam, img);
    int n = 0;  // rows of the middle column that are floor (floor_a/b are greenish: g > b)
    for (int row = 0; row < img.height; ++row) n += img.at(16, row)[1] > img.at(16, row)[2];
    return n;
  };
  const int level = floor_rows(0), up = floor_rows(0.1f), down = floor_rows(-0.1f);
  EXPECT_EQ(level, 24);  // the horizon at mid-height
  EXPECT_LT(up, level);
  EXPECT_GT(down, level);
  // f = 24 / tan(30 deg) = 41.6 rows per unit slope: tan(0.1) shifts the horizon by ~4.2 rows.
  EXPECT_NEAR(level - up, 4, 1);
  EXPECT_NEAR(down - level, 4, 1);
}

TEST(EnvRenderers, EveryPaperSizeRenders) {
  const int sizes[][2] = {{324, 244}, {259, 195}, {194, 146}, {129, 97}, {64, 48}, {80, 60}};
  for (const char* name : {"boxroom", "drone", "drone-obstacles"})
    for (const auto& wh : sizes) {
      EnvOptions o;
      o.width = wh[0];
      o.height = wh[1];
      auto env = make_env(name, o);
      env->reset(3);
      const Image& img = env->observation();
      ASSERT_EQ(img.width, wh[0]);
      ASSERT_EQ(img.height, wh[1]);
      std::set<uint32_t> colors;
      for (size_t i = 0; i < img.pixels.size(); i += 3)
        colors.insert(img.pixels[i] << 16 | img.pixels[i + 1] << 8 | img.pixels[i + 2]);
      EXPECT_GT(colors.size(), 5u) << name << " " << wh[0] << "x" << wh[1];
    }
  EnvOptions bad;
  bad.width = 4;
  bad.height = 4;
  EXPECT_THROW(make_env("drone", bad), std::invalid_argument);
}

TEST(EnvRenderers, TargetIsVisibleSomewhereInTheEpisode) {
  // The instructed object's colour shows up in the view while the oracle approaches it.
  for (const char* name : {"boxroom", "drone"}) {
    EnvOptions o;
    o.width = 64;
    o.height = 48;
    auto env = make_env(name, o);
    int seen = 0;
    for (uint64_t seed = 0; seed < 20; ++seed) {
      env->reset(seed);
      bool saw = false;
      for (int i = 0; i < 300; ++i) {
        const Image& img = env->observation();
        for (size_t p = 0; p + 2 < img.pixels.size() && !saw; p += 3) {
          const int r = img.pixels[p], g = img.pixels[p + 1], b = img.pixels[p + 2];
          const int t = env->instruction().target;
          const std::string color = env->info().instructions->colors()[t];
          if (color == "red") saw = r > 100 && r > 3 * g && r > 3 * b;
          if (color == "blue") saw = b > 100 && b > 2 * r && b > 2 * g;
          if (color == "green") saw = g > 100 && g > 2 * r && g > 2 * b;
          if (color == "yellow") saw = r > 100 && g > 100 && b * 3 < r;
        }
        if (saw) break;
        const StepResult r = env->step(env->oracle_action());
        if (r.terminated || r.truncated) break;
      }
      seen += saw;
    }
    EXPECT_GE(seen, 19) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(All, EveryEnv, ::testing::Values("gotodoor", "boxroom", "drone", "drone-obstacles", "drone-relations"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n) c = c == '-' ? '_' : c;
                           return n;
                         });

}  // namespace
}  // namespace glider::envs
