<?xml version="1.0" encoding="UTF-8"?>
<!-- The main lane runs through (up_0 -> E0_1 -> E1_0); the ramp lane (E0_0) starts at x = 0
     and ends at x = 180 (a lane drop). -->
<connections>
    <connection from="up" to="E0" fromLane="0" toLane="1"/>
    <connection from="E0" to="E1" fromLane="1" toLane="0"/>
</connections>
