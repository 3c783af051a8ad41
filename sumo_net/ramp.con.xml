<?xml version="1.0" encoding="UTF-8"?>
<!-- Only the main lane continues: the ramp lane (E0_0) ends at x=180 (a lane drop). -->
<connections>
    <connection from="E0" to="E1" fromLane="1" toLane="0"/>
</connections>
