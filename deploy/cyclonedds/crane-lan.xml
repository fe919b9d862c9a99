<?xml version="1.0" encoding="UTF-8"?>
<!--
  Cyclone DDS profile of the crane LAN (installed as /etc/cranepick/cyclonedds.xml; docs/deploy.md).
  DDS runs on the crane PC's LAN interface only, never on loopback and never on a plant network:
  set NetworkInterface to the interface that faces the crane LAN. Discovery is unicast to the
  listed peers (the crane PC itself and any second PC that runs the camera or crane-view), so no
  multicast leaves the interface. Tests and development use loopback.xml instead.
-->
<CycloneDDS xmlns="https://cdds.io/config"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:schemaLocation="https://cdds.io/config https://raw.githubusercontent.com/eclipse-cyclonedds/cyclonedds/releases/0.10.x/etc/cyclonedds.xsd">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="eth1" multicast="false"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <DontRoute>true</DontRoute>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="192.168.10.2"/>
        <Peer address="192.168.10.3"/>
      </Peers>
    </Discovery>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
