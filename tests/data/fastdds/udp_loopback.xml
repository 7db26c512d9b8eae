<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participants that talk over UDP on the loopback interface only: no shared memory, and
  nothing leaves the host. tests/test_faults.py runs the nodes it kills (SIGKILL) and restarts with
  this profile and ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (rmw_fastrtps adds shared memory itself
  under LOCALHOST). Fast DDS 2.14's shared-memory transport can lose every message to a process
  restarted after a crash: the new process re-creates the crashed one's port segment while the
  survivors keep writing into the old one (eProsima/Fast-DDS issue 5053, pull requests 4728, 4737).
  See docs/reliability.md, "Faults in a running graph".
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="udp_loopback_participant" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>udp_loopback</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
