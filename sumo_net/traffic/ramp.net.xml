<?xml version="1.0" encoding="UTF-8"?>

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-500.00,1.75,680.00,1.75" origBoundary="-500.00,1.75,680.00,1.75" projParameter="!"/>

    <edge id="E0" from="start" to="ramp_end" priority="-1">
        <lane id="E0_0" index="0" speed="25.00" length="180.00" width="3.50" shape="0.00,-3.50 180.00,-3.50"/>
        <lane id="E0_1" index="1" speed="25.00" length="180.00" width="3.50" shape="0.00,0.00 180.00,0.00"/>
    </edge>
    <edge id="E1" from="ramp_end" to="end" priority="-1">
        <lane id="E1_0" index="0" speed="25.00" length="500.00" width="3.50" shape="180.00,0.00 680.00,0.00"/>
    </edge>
    <edge id="up" from="main_in" to="start" priority="-1">
        <lane id="up_0" index="0" speed="25.00" length="500.00" width="3.50" shape="-500.00,0.00 0.00,0.00"/>
    </edge>

    <junction id="end" type="dead_end" x="680.00" y="1.75" incLanes="E1_0" intLanes="" shape="680.00,-1.75 680.00,1.75" radius="0.00"/>
    <junction id="main_in" type="dead_end" x="-500.00" y="1.75" incLanes="" intLanes="" shape="-500.00,1.75 -500.00,-1.75" radius="0.00"/>
    <junction id="ramp_end" type="priority" x="180.00" y="1.75" incLanes="E0_0 E0_1" intLanes="" shape="180.00,1.75 180.00,-5.25 180.00,1.75" radius="0.00">
        <request index="0" response="0" foes="0"/>
    </junction>
    <junction id="start" type="priority" x="0.00" y="1.75" incLanes="up_0" intLanes="" shape="0.00,1.75 0.00,-1.75 0.00,1.75" radius="0.00">
        <request index="0" response="0" foes="0"/>
    </junction>

    <connection from="E0" to="E1" fromLane="1" toLane="0" dir="s" state="M"/>
    <connection from="up" to="E0" fromLane="0" toLane="1" dir="s" state="M"/>

</net>
