<?xml version="1.0" encoding="UTF-8"?>
<edges>
    <edge id="main_in" from="A" to="J1" numLanes="1" speed="25.0"/>
    <edge id="ramp_in" from="R" to="J1" numLanes="1" speed="25.0"/>
    <edge id="merge" from="J1" to="J2" numLanes="2" speed="25.0"/>
    <edge id="main_out" from="J2" to="B" numLanes="1" speed="25.0"/>
</edges>
