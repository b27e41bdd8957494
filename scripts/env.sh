# Source me: bootstraps ./.venv from requirements.txt (once, or when it changes) and sets the
# environment the ROS 2 wheels need. Used by scripts/main, scripts/test and .ci/run.
# Errexit during set-up, then the caller's own setting back (scripts/test runs set -e: a
# failing lint or docs check must fail the run, not be switched off by sourcing this file).
case $- in *e*) _errexit=1 ;; *) _errexit=0 ;; esac
set -e
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_venv="$_root/.venv"
_stamp="$_venv/.requirements.sha256"
_want="$(sha256sum "$_root/requirements.txt" "$_root/setup.py" | sha256sum | cut -d' ' -f1)"
if [ ! -x "$_venv/bin/python" ] || [ "$(cat "$_stamp" 2>/dev/null)" != "$_want" ]; then
  echo "[aeroelastic_ros] setting up $_venv (one time) ..." >&2
  python3 -m venv "$_venv"
  "$_venv/bin/pip" install -q --disable-pip-version-check -r "$_root/requirements.txt"
  "$_venv/bin/pip" install -q --disable-pip-version-check --no-deps -e "$_root"
  echo "$_want" > "$_stamp"
fi
export VIRTUAL_ENV="$_venv"
export PATH="$_venv/bin:$PATH"
# The interface package aeroelastic_msgs (interfaces/), built with colcon into the venv when its
# files or the requirements change (scripts/build-msgs), on the paths a sourced setup.bash sets.
_msgs="$_venv/aeroelastic_msgs"
_want="$(cd "$_root" && find interfaces/aeroelastic_msgs -type f -print0 | LC_ALL=C sort -z \
  | xargs -0 sha256sum | cat - requirements.txt | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$_msgs/.stamp" 2>/dev/null)" != "$_want" ]; then
  rm -f "$_msgs/.stamp"
  "$_venv/bin/python" "$_root/scripts/build-msgs"
  echo "$_want" > "$_msgs/.stamp"
fi
_msgs="$_msgs/install"
for _sp in "$_msgs"/lib/python3*/site-packages; do
  export PYTHONPATH="$_sp${PYTHONPATH:+:$PYTHONPATH}"
done
export LD_LIBRARY_PATH="$_msgs/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
# The PyPI ROS wheels install share/<pkg> under the venv but do not set this (see README).
export AMENT_PREFIX_PATH="$_msgs:$_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# Everything stays on this host unless the user says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# LOCALHOST limits discovery only; this profile binds Fast DDS's UDP sockets to 127.0.0.1 too.
if [ "$ROS_AUTOMATIC_DISCOVERY_RANGE" = LOCALHOST ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_root/aeroelastic_ros/fastdds_localhost.xml}"
fi
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Small dense matrices: one BLAS thread is fastest, and threads fight the 1 kHz loops.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
unset _root _venv _stamp _want _msgs _sp
[ "$_errexit" = 1 ] || set +e
unset _errexit
