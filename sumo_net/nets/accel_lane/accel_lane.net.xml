<?xml version="1.0" encoding="UTF-8"?>

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,30.00" convBoundary="0.00,0.00,800.00,30.00" origBoundary="0.00,-30.00,800.00,0.00" projParameter="!"/>

    <edge id=":J1_0" function="internal">
        <lane id=":J1_0_0" index="0" speed="25.00" length="3.24" shape="277.18,24.96 278.13,25.10 278.79,25.17 279.45,25.20 280.41,25.20"/>
    </edge>
    <edge id=":J1_1" function="internal">
        <lane id=":J1_1_0" index="0" speed="25.00" length="3.24" shape="277.17,28.40 280.41,28.40"/>
    </edge>
    <edge id=":J2_0" function="internal">
        <lane id=":J2_0_0" index="0" speed="25.00" length="8.00" shape="596.00,28.40 604.00,28.40"/>
    </edge>

    <edge id="main_in" from="A" to="J1" priority="-1">
        <lane id="main_in_0" index="0" speed="25.00" length="277.17" shape="0.00,28.40 277.17,28.40"/>
    </edge>
    <edge id="main_out" from="J2" to="B" priority="-1">
        <lane id="main_out_0" index="0" speed="25.00" length="196.00" shape="604.00,28.40 800.00,28.40"/>
    </edge>
    <edge id="merge" from="J1" to="J2" priority="-1">
        <lane id="merge_0" index="0" speed="25.00" length="315.59" acceleration="1" shape="280.41,25.20 596.00,25.20"/>
        <lane id="merge_1" index="1" speed="25.00" length="315.59" shape="280.41,28.40 596.00,28.40"/>
    </edge>
    <edge id="ramp_in" from="R" to="J1" priority="-1">
        <lane id="ramp_in_0" index="0" speed="25.00" length="178.93" shape="100.24,-1.58 277.18,24.96"/>
    </edge>

    <junction id="A" type="dead_end" x="0.00" y="30.00" incLanes="" intLanes="" shape="0.00,30.00 0.00,26.80"/>
    <junction id="B" type="dead_end" x="800.00" y="30.00" incLanes="main_out_0" intLanes="" shape="800.00,26.80 800.00,30.00"/>
    <junction id="J1" type="priority" x="300.00" y="30.00" incLanes="ramp_in_0 main_in_0" intLanes=":J1_0_0 :J1_1_0" shape="280.41,30.00 280.41,23.60 279.30,23.59 278.91,23.57 278.52,23.53 278.05,23.47 277.42,23.38 276.95,26.54 277.17,26.80 277.17,30.00">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="J2" type="priority" x="600.00" y="30.00" incLanes="merge_0 merge_1" intLanes=":J2_0_0" shape="604.00,30.00 604.00,26.80 600.97,25.97 599.03,24.43 597.79,23.84 596.00,23.60 596.00,30.00">
        <request index="0" response="0" foes="0" cont="0"/>
    </junction>
    <junction id="R" type="dead_end" x="100.00" y="0.00" incLanes="" intLanes="" shape="100.00,0.00 100.47,-3.16"/>

    <connection from="main_in" to="merge" fromLane="0" toLane="1" via=":J1_1_0" dir="s" state="M"/>
    <connection from="merge" to="main_out" fromLane="1" toLane="0" via=":J2_0_0" dir="s" state="M"/>
    <connection from="ramp_in" to="merge" fromLane="0" toLane="0" via=":J1_0_0" dir="s" state="M"/>

    <connection from=":J1_0" to="merge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_1" to="merge" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":J2_0" to="main_out" fromLane="0" toLane="0" dir="s" state="M"/>

</net>
