<?xml version="1.0" encoding="UTF-8"?>

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="-391390.73,-5817732.02" convBoundary="0.00,0.00,901.01,123.78" origBoundary="13.400000,52.498922,13.413281,52.500045" projParameter="+proj=utm +zone=33 +ellps=WGS84 +datum=WGS84 +units=m +no_defs"/>

    <type id="highway.motorway" priority="14" numLanes="2" speed="39.44" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" oneway="1"/>
    <type id="highway.motorway_link" priority="9" numLanes="1" speed="22.22" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" oneway="1"/>

    <edge id=":3_0" function="internal">
        <lane id=":3_0_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="16.49" length="6.42" shape="388.56,109.65 390.32,110.40 391.55,110.93 392.81,111.23 394.69,111.29"/>
    </edge>
    <edge id=":3_1" function="internal">
        <lane id=":3_1_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="6.90" shape="387.96,113.35 389.99,113.47 391.36,113.89 392.73,114.32 394.76,114.49"/>
        <lane id=":3_1_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="6.90" shape="388.11,116.55 390.12,116.67 391.47,117.09 392.82,117.52 394.83,117.69"/>
    </edge>
    <edge id=":5_0" function="internal">
        <lane id=":5_0_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="8.11" shape="697.10,102.90 699.42,102.55 700.94,101.92 702.46,101.24 704.77,100.77"/>
        <lane id=":5_0_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="8.11" shape="697.23,106.10 699.60,105.75 701.16,105.11 702.72,104.43 705.08,103.95"/>
    </edge>

    <edge id="100" from="1" to="3" priority="14" type="highway.motorway" spreadType="center" shape="0.00,123.22 200.43,123.78 400.64,114.36">
        <lane id="100_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="388.24" shape="0.00,121.62 200.39,122.18 387.96,113.35"/>
        <lane id="100_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="388.24" shape="-0.00,124.82 200.47,125.38 388.11,116.55"/>
    </edge>
    <edge id="101" from="3" to="5" priority="14" type="highway.motorway" spreadType="center" shape="400.64,114.36 450.73,113.26 701.02,102.74">
        <lane id="101_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="302.57" acceleration="1" shape="394.69,111.29 450.63,110.06 696.96,99.71"/>
        <lane id="101_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="302.57" shape="394.76,114.49 450.73,113.26 697.10,102.90"/>
        <lane id="101_2" index="2" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="302.57" shape="394.83,117.69 450.83,116.46 697.23,106.10"/>
    </edge>
    <edge id="102" from="5" to="6" priority="14" type="highway.motorway" spreadType="center">
        <lane id="102_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="197.00" shape="704.77,100.77 900.86,81.75"/>
        <lane id="102_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="197.00" shape="705.08,103.95 901.16,84.93"/>
    </edge>
    <edge id="200" from="10" to="3" priority="9" type="highway.motorway_link" spreadType="center" shape="147.59,0.00 258.87,47.52 340.00,90.71 400.64,114.36">
        <lane id="200_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="25.00" length="265.04" shape="147.59,0.00 258.87,47.52 340.00,90.71 388.56,109.65"/>
    </edge>

    <junction id="1" type="dead_end" x="0.00" y="123.22" incLanes="" intLanes="" shape="-0.01,126.42 0.01,120.02"/>
    <junction id="10" type="dead_end" x="147.59" y="0.00" incLanes="" intLanes="" shape="146.96,1.47 148.22,-1.47"/>
    <junction id="3" type="priority" x="400.64" y="114.36" incLanes="200_0 100_0 100_1" intLanes=":3_0_0 :3_1_0 :3_1_1" shape="394.86,119.29 394.65,109.69 392.55,109.55 391.83,109.34 391.12,109.03 390.28,108.64 389.15,108.16 387.98,111.14 387.88,111.76 388.18,118.15 390.67,118.39 391.52,118.69 392.38,118.99 393.43,119.22">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="5" type="priority" x="701.02" y="102.74" incLanes="101_0 101_1 101_2" intLanes=":5_0_0 :5_0_1" shape="705.24,105.55 704.62,99.18 701.76,99.03 700.76,98.72 699.77,98.40 698.55,98.16 696.90,98.11 697.30,107.70 700.27,107.15 701.27,106.71 702.27,106.24 703.51,105.83">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="6" type="dead_end" x="901.01" y="83.34" incLanes="102_0 102_1" intLanes="" shape="900.70,80.15 901.32,86.53"/>

    <connection from="100" to="101" fromLane="0" toLane="1" via=":3_1_0" dir="s" state="M"/>
    <connection from="100" to="101" fromLane="1" toLane="2" via=":3_1_1" dir="s" state="M"/>
    <connection from="101" to="102" fromLane="1" toLane="0" via=":5_0_0" dir="s" state="M"/>
    <connection from="101" to="102" fromLane="2" toLane="1" via=":5_0_1" dir="s" state="M"/>
    <connection from="200" to="101" fromLane="0" toLane="0" via=":3_0_0" dir="s" state="M"/>

    <connection from=":3_0" to="101" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":3_1" to="101" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":3_1" to="101" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":5_0" to="102" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":5_0" to="102" fromLane="1" toLane="1" dir="s" state="M"/>

</net>
