<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS 0.10 configuration for one host, loopback only, no multicast: the tests and the
     demo (docs/dds.md). Facts behind each line: ../shared/STACK.md "Cyclone DDS 0.10.2 on one host".
     For daemons on separate hosts, copy this file per host with that host's interface address and
     the other hosts as peers (tests/services/dds/dds_netns_test.sh does exactly that). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <!-- Fewer, larger datagrams: images are up to 300 kB. -->
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <!-- Without multicast, unicast discovery needs participant indices (ports) to probe. -->
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <!-- At most net.core.rmem_max (4 MiB here): asking for more fails participant creation. -->
      <SocketReceiveBufferSize min="default" max="4MiB"/>
    </Internal>
  </Domain>
</CycloneDDS>
