#!/usr/bin/env bash
# The two daemons on "separate hosts": two network namespaces joined by a veth pair, each with
# its own Cyclone XML (its interface address, the other host as unicast peer, no multicast),
# written here exactly as an operator would per host. Nothing else differs from the loopback
# run: ingestd (with the station) in namespace A, archiverd in namespace B; the product must hold
# every sample the station sent. Exits 77 (CTest: skipped) with a message when namespaces cannot
# be made (not root, no CAP_NET_ADMIN, no iproute2).
# Usage: dds_netns_test.sh BUILD_DIR SOURCE_DIR
set -uo pipefail
build="$1"
src="$2"
skip() { echo "SKIPPED: $*"; exit 77; }
command -v ip > /dev/null || skip "iproute2 (ip) not installed"
tag="$$"
a="aosat_a_$tag"
b="aosat_b_$tag"
ip netns add "$a" 2> /dev/null || skip "cannot create network namespaces here (needs root / CAP_NET_ADMIN)"
dir=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -9 "$p" 2> /dev/null; done
  wait 2> /dev/null
  ip netns del "$a" 2> /dev/null
  ip netns del "$b" 2> /dev/null
  rm -rf "$dir"
}
trap cleanup EXIT
ip netns add "$b" || skip "cannot create a second namespace"
net=$(( tag % 200 + 20 ))
addr_a="10.231.$net.1"
addr_b="10.231.$net.2"
ip link add "va$tag" type veth peer name "vb$tag" || skip "cannot create a veth pair"
ip link set "va$tag" netns "$a"
ip link set "vb$tag" netns "$b"
ip -n "$a" addr add "$addr_a/30" dev "va$tag"
ip -n "$b" addr add "$addr_b/30" dev "vb$tag"
for ns in "$a" "$b"; do ip -n "$ns" link set lo up; done
ip -n "$a" link set "va$tag" up
ip -n "$b" link set "vb$tag" up

host_xml() {  # $1 own address, $2 peer address
  cat <<XML
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces><NetworkInterface address="$1"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <Peers><Peer address="$2"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
XML
}
host_xml "$addr_a" "$addr_b" > "$dir/cyclone_a.xml"
host_xml "$addr_b" "$addr_a" > "$dir/cyclone_b.xml"
domain=$(( tag % 100 + 100 ))

ip netns exec "$a" "$build/tests/services/dds/dds_test_station" "$dir/port" "$dir/truth.json" 10 20 \
  2> "$dir/station.err" &
pids+=($!)
for _ in $(seq 1 600); do [ -s "$dir/port" ] && break; sleep 0.1; done
[ -s "$dir/port" ] || { echo "FAIL: station did not start"; cat "$dir/station.err"; exit 1; }
port=$(cat "$dir/port")
cat > "$dir/ingestd.toml" <<TOML
[ingestd]
source = "tcp://127.0.0.1:$port"
pass_id = 3
pass_name = "NETNS-PASS"
raw_archive = "raw/pass.cadu"
[dds]
domain_id = $domain
cyclone_config = "cyclone_a.xml"
TOML
cat > "$dir/archiverd.toml" <<TOML
[archiverd]
product = "out/pass.h5"
pass_name = "NETNS-PASS"
finish_idle_s = 2.0
[dds]
domain_id = $domain
cyclone_config = "cyclone_b.xml"
TOML
ip netns exec "$b" "$build/services/archiverd/aosat-archiverd" "$dir/archiverd.toml" 2> "$dir/archiverd.err" &
arch=$!
pids+=($arch)
ip netns exec "$a" "$build/services/ingestd/aosat-ingestd" "$dir/ingestd.toml" 2> "$dir/ingestd.err" &
pids+=($!)
ok=0
for _ in $(seq 1 450); do
  if ! kill -0 "$arch" 2> /dev/null; then ok=1; break; fi
  sleep 0.1
done
if [ "$ok" != 1 ]; then
  echo "FAIL: archiverd in namespace $b did not finish the pass within 45 s"
  tail -5 "$dir/ingestd.err" "$dir/archiverd.err"
  exit 1
fi
wait "$arch"
rc=$?
[ "$rc" = 0 ] || { echo "FAIL: archiverd exited $rc"; tail -5 "$dir/archiverd.err"; exit 1; }
sent=$(/usr/bin/python3 -c "import json,sys; print(len(json.load(open(sys.argv[1]))['samples']))" "$dir/truth.json")
archived=$(/usr/bin/python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['samples_archived'], r['missing_packet_count'], r['complete'])" "$dir/out/pass.h5.missing.json")
read -r n_arch n_missing complete <<< "$archived"
echo "netns: station sent $sent samples in $a; archiverd in $b archived $n_arch, missing packets $n_missing, complete $complete"
grep -h "up:\|complete\|finished" "$dir/ingestd.err" "$dir/archiverd.err"
[ "$n_arch" = "$sent" ] && [ "$n_missing" = 0 ] && [ "$complete" = True ] || { echo "FAIL"; exit 1; }
echo "PASS"
