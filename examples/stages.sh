# Sourced by the examples' long scripts: stage NAME COMMAND... runs COMMAND once, logging its minutes; a finished
# stage leaves done/NAME (its minutes) and is skipped on a rerun.
stage() {
  local name=$1
  shift
  [ -e "done/$name" ] && return 0
  local start=$SECONDS
  echo "== $name: $(date -u +%H:%M:%S)"
  "$@" || return  # a failed stage leaves no done/NAME
  echo "== $name: $(((SECONDS - start) / 60)).$(((SECONDS - start) % 60 * 10 / 60)) minutes" | tee "done/$name"
}
