# Helpers the CLI test scripts source (after setting $work, their scratch directory).

# expect_error SUBSTRING -- command...: the command must exit 2 (a user error) with a
# message containing SUBSTRING.
expect_error() {
  local want="$1"; shift 2
  set +e; "$@" > "$work/err.txt" 2>&1; local status=$?; set -e
  cat "$work/err.txt"
  [ $status -eq 2 ] || { echo "FAIL: expected exit 2, got $status: $*"; exit 1; }
  grep -qF -- "$want" "$work/err.txt" || { echo "FAIL: message lacks '$want'"; exit 1; }
}
