#!/bin/sh
# Installs the aosat .deb in a throwaway root and runs passes there with the installed programs,
# configs and user (debian_install_pass_test.cpp; docs/deploy.md "The install test").
#   unshare -m -n -p -f --propagation private sh install_and_run_passes.sh DEB WORK PASSES
# Run in private mount, network and PID namespaces: the root is an overlay over / whose upper
# layer is a tmpfs (nothing written reaches this machine's disk, all of it goes with the mount
# namespace), the network is a loopback of its own (the installed configs' station port and DDS
# domain 0 collide with nothing), and every process it starts dies with its PID namespace.
# WORK/out is the one folder shared with the caller: the .deb is read from it, and the results
# are left there. Exit status: 0 done, 77 this machine cannot make the root (the reason on
# stdout, first line "SKIP: ..."), anything else a failure (the logs in WORK/out).
set -eu
deb="$1"
work="$2"
passes="$3"
out="$work/out"
root="$work/root"
skip() {
  echo "SKIP: $*"
  exit 77
}

# ---- The root (a failure here is a missing capability, not a failed test) ----
mkdir -p "$root" "$work/layer" "$out"
mount -t tmpfs -o size=4g,mode=0755 aosat-layer "$work/layer" || skip "no tmpfs mount"
mkdir "$work/layer/upper" "$work/layer/work"
mount -t overlay aosat-root -o "lowerdir=/,upperdir=$work/layer/upper,workdir=$work/layer/work" \
  "$root" || skip "no overlay mount over /"
mount -t proc proc "$root/proc" || skip "no proc mount in a PID namespace"
mount --rbind /dev "$root/dev" || skip "no bind mount of /dev"
mount -t tmpfs tmpfs "$root/tmp" || skip "no tmpfs on /tmp"
mount -t tmpfs tmpfs "$root/run" || skip "no tmpfs on /run"
mkdir -p "$root/mnt/aosat-test"
mount --bind "$out" "$root/mnt/aosat-test" || skip "no bind mount of the work folder"
ip link set lo up 2> /dev/null || skip "no loopback in a private network namespace (ip link)"

# dpkg resolves the package's Depends against this machine's dpkg database (the overlay's lower
# layer): a library installed some other way is a machine that cannot take the package here.
missing=""
for dep in $(dpkg-deb -f "$deb" Depends | tr ',' '\n' | sed 's/|.*//; s/(.*)//; s/[[:space:]]//g'); do
  dpkg -s "$dep" > /dev/null 2>&1 || missing="$missing $dep"
done
[ -z "$missing" ] || skip "the package's Depends are not installed on this machine:$missing"

cp "$deb" "$out/aosat.deb"
in_root() { env PATH=/usr/sbin:/usr/bin:/sbin:/bin chroot "$root" "$@"; }

# ---- Install: the postinst makes the aosat user and /var/lib/aosat ----
in_root dpkg -i /mnt/aosat-test/aosat.deb > "$out/dpkg.log" 2>&1 || {
  echo "dpkg -i failed:"
  cat "$out/dpkg.log"
  exit 1
}
in_root getent passwd aosat > "$out/passwd.txt"
in_root stat -c '%U:%G:%a %n' /var/lib/aosat /var/lib/aosat/beds /etc/aosat/pki > "$out/dirs.txt"

# ---- Passes, the daemons as the units start them: installed program, installed config, the
# aosat user, in /var/lib/aosat ----
# Started in the background only: each exec keeps the one PID ($!) down to the program.
start_as_aosat() {
  exec env PATH=/usr/sbin:/usr/bin:/sbin:/bin chroot "$root" setpriv --reuid=aosat --regid=aosat \
    --init-groups --reset-env sh -c 'cd /var/lib/aosat && exec "$@"' sh "$@"
}
# The station front end the installed ingestd.toml connects to (source = "tcp://127.0.0.1:PORT").
port=$(sed -n 's|^source = "tcp://127.0.0.1:\([0-9]*\)".*|\1|p' "$root/etc/aosat/ingestd.toml")
[ -n "$port" ] || {
  echo "no tcp://127.0.0.1:PORT source in /etc/aosat/ingestd.toml"
  exit 1
}
# Waits up to $2 s for our child $1 to exit; its exit status is left in $rc. (The root's /proc is
# this PID namespace's: an exited child stays there as a zombie until waited for.)
wait_exit() {
  n=0
  while [ -e "$root/proc/$1" ] && [ "$(cut -d' ' -f3 "$root/proc/$1/stat" 2> /dev/null)" != "Z" ]; do
    n=$((n + 1))
    [ "$n" -le $(($2 * 10)) ] || return 1
    sleep 0.1
  done
  rc=0
  wait "$1" || rc=$?
}
# Waits up to $3 s for the text $2 in the log $1.
wait_log() {
  n=0
  until grep -q "$2" "$1" 2> /dev/null; do
    n=$((n + 1))
    [ "$n" -le $(($3 * 10)) ] || return 1
    sleep 0.1
  done
}
fail() {
  echo "$*"
  exit 1
}
ingestd=""
p=1
while [ "$p" -le "$passes" ]; do
  log="$out/pass$p"
  start_as_aosat /opt/aosat/bin/aosat-archiverd /etc/aosat/archiverd.toml 2> "$log.archiverd.log" &
  archiverd=$!
  if [ -n "$ingestd" ]; then
    # As under systemd: the archiver is back (Restart=always) while the last pass's ingestd is
    # still up serving it; it must leave that finished pass alone and wait for the next.
    wait_log "$log.archiverd.log" "is archived already" 60 ||
      fail "pass $p: the new archiver did not leave pass $((p - 1)) alone"
    kill -TERM "$ingestd"
    wait_exit "$ingestd" 30 || fail "ingestd of pass $((p - 1)) did not stop on SIGTERM"
    echo "ingestd $rc" >> "$out/pass$((p - 1)).exit"
  fi
  start_as_aosat /opt/aosat/bin/aosat-reconstructd /etc/aosat/reconstructd.toml 2> "$log.reconstructd.log" &
  reconstructd=$!
  start_as_aosat /opt/aosat/bin/aosat-checkd /etc/aosat/checkd.toml 2> "$log.checkd.log" &
  checkd=$!
  start_as_aosat /opt/aosat/bin/aosat-ingestd /etc/aosat/ingestd.toml 2> "$log.ingestd.log" &
  ingestd=$!
  # A short pass at 10x the link rate, served as the station front end would (pass 2: an orbit
  # later, with part of pass 1's playback dumped again).
  second=""
  [ "$p" -eq 1 ] || second="--second-pass"
  start_as_aosat /opt/aosat/bin/aosat emulate --tcp "$port" --duration "${AOSAT_INSTALL_PASS_S:-20}" \
    --rate-x 10 $second --quiet 2> "$log.emulate.log" &
  emulate=$!
  for d in archiverd reconstructd checkd; do
    eval pid=\$$d
    wait_exit "$pid" 150 || fail "pass $p: aosat-$d did not finish within 150 s"
    echo "$d $rc" >> "$log.exit"
  done
  wait_exit "$emulate" 10 || fail "pass $p: the emulator did not exit"
  p=$((p + 1))
done
# ingestd stays up after its pass (exit_after_pass = false) until stopped, as systemd stops it.
kill -TERM "$ingestd"
wait_exit "$ingestd" 30 || fail "ingestd of pass $passes did not stop on SIGTERM"
echo "ingestd $rc" >> "$out/pass$passes.exit"

# ---- What the station holds, and the same raw archives decoded by the installed aosat ----
cp "$root/var/lib/aosat/raw/ingestd.pass" "$out/ingestd.pass"
cp "$root/var/lib/aosat/catalogue.sqlite" "$out/catalogue.sqlite"
mkdir -p "$out/products" "$out/raw" "$out/cli"
cp "$root/var/lib/aosat/products/"* "$out/products/"
cp "$root/var/lib/aosat/raw/"*.cadu "$root/var/lib/aosat/raw/"*.json "$out/raw/"
ls -ln "$root/var/lib/aosat/products" "$root/var/lib/aosat/raw" > "$out/listing.txt"
for raw in "$out/raw/"*.cadu; do
  name=$(basename "$raw" .cadu)
  in_root /opt/aosat/bin/aosat ingest "/mnt/aosat-test/raw/$name.cadu" \
    --out "/mnt/aosat-test/cli/$name.h5" --quiet > "$out/cli/$name.log" 2>&1
done
echo "done"
