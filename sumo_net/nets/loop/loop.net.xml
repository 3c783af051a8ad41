<?xml version="1.0" encoding="UTF-8"?>

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,110.00" convBoundary="0.00,0.00,858.98,270.99" origBoundary="0.00,-110.00,858.98,160.99" projParameter="!"/>

    <edge id=":J1_0" function="internal">
        <lane id=":J1_0_0" index="0" speed="25.00" length="20.67" shape="355.85,101.76 359.71,102.11 364.16,102.16 369.61,102.07 376.50,102.00"/>
    </edge>
    <edge id=":J1_1" function="internal">
        <lane id=":J1_1_0" index="0" speed="25.00" length="20.67" shape="355.83,105.20 376.50,105.20"/>
        <lane id=":J1_1_1" index="1" speed="25.00" length="20.67" shape="355.83,108.40 376.50,108.40"/>
    </edge>
    <edge id=":J2_0" function="internal">
        <lane id=":J2_0_0" index="0" speed="25.00" length="7.87" shape="691.09,155.40 698.35,158.62"/>
        <lane id=":J2_0_1" index="1" speed="25.00" length="7.87" shape="689.86,158.36 697.00,161.51"/>
    </edge>

    <edge id="main_in" from="A" to="J1" priority="-1">
        <lane id="main_in_0" index="0" speed="25.00" length="355.83" shape="0.00,105.20 355.83,105.20"/>
        <lane id="main_in_1" index="1" speed="25.00" length="355.83" shape="0.00,108.40 355.83,108.40"/>
    </edge>
    <edge id="main_out" from="J2" to="B" priority="-1" shape="692.83,161.33 715.47,171.93 737.66,183.45 759.34,195.89 780.49,209.22 801.06,223.42 821.02,238.47 840.34,254.33 858.98,270.99">
        <lane id="main_out_0" index="0" speed="25.00" length="197.07" shape="698.35,158.62 717.59,167.62 739.96,179.24 761.82,191.78 783.13,205.21 803.87,219.53 823.99,234.70 843.46,250.68 862.18,267.41"/>
        <lane id="main_out_1" index="1" speed="25.00" length="197.07" shape="697.00,161.51 716.18,170.49 738.43,182.05 760.17,194.52 781.37,207.88 802.00,222.12 822.01,237.21 841.38,253.11 860.05,269.80"/>
    </edge>
    <edge id="merge" from="J1" to="J2" priority="-1" shape="400.00,110.00 450.00,110.00 474.99,110.52 499.94,112.08 524.80,114.68 549.54,118.31 574.10,122.97 598.44,128.65 622.53,135.34 646.32,143.03 669.76,151.70 692.83,161.33">
        <lane id="merge_0" index="0" speed="25.00" length="321.49" acceleration="1" shape="376.50,102.00 450.08,102.00 475.32,102.53 500.61,104.11 525.80,106.74 550.87,110.42 575.76,115.14 600.42,120.90 624.83,127.68 648.94,135.47 672.69,144.25 692.32,152.45"/>
        <lane id="merge_1" index="1" speed="25.00" length="321.49" shape="376.50,105.20 450.05,105.20 475.19,105.72 500.34,107.30 525.40,109.92 550.34,113.58 575.09,118.27 599.63,124.00 623.91,130.74 647.89,138.49 671.52,147.23 691.09,155.40"/>
        <lane id="merge_2" index="2" speed="25.00" length="321.49" shape="376.50,108.40 450.02,108.40 475.06,108.92 500.07,110.49 525.00,113.09 549.81,116.73 574.43,121.40 598.84,127.10 622.99,133.81 646.84,141.52 670.35,150.21 689.86,158.36"/>
    </edge>
    <edge id="ramp_in" from="R" to="J1" priority="-1" shape="240.00,40.00 238.64,29.65 234.64,20.00 228.28,11.72 220.00,5.36 210.35,1.36 200.00,0.00 189.65,1.36 180.00,5.36 171.72,11.72 165.36,20.00 161.36,29.65 160.00,40.00 161.36,50.35 165.36,60.00 171.72,68.28 180.00,74.64 189.65,78.64 200.00,80.00 400.00,110.00">
        <lane id="ramp_in_0" index="0" speed="25.00" length="338.18" shape="238.41,40.21 237.08,30.07 233.24,20.81 227.14,12.86 219.19,6.76 209.93,2.92 200.00,1.61 190.07,2.92 180.81,6.76 172.86,12.86 166.76,20.81 162.92,30.07 161.61,40.00 162.92,49.93 166.76,59.19 172.86,67.14 180.81,73.24 190.07,77.08 200.22,78.42 355.85,101.76"/>
    </edge>

    <junction id="A" type="dead_end" x="0.00" y="110.00" incLanes="" intLanes="" shape="0.00,110.00 0.00,103.60"/>
    <junction id="B" type="dead_end" x="858.98" y="270.99" incLanes="main_out_0 main_out_1" intLanes="" shape="863.24,266.22 858.98,270.99"/>
    <junction id="J1" type="priority" x="400.00" y="110.00" incLanes="ramp_in_0 main_in_0 main_in_1" intLanes=":J1_0_0 :J1_1_0 :J1_1_1" shape="376.50,110.00 376.50,100.40 372.15,100.49 368.91,100.68 366.25,100.86 363.60,100.91 360.40,100.72 356.09,100.18 355.61,103.34 355.83,103.60 355.83,110.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="J2" type="priority" x="692.83" y="161.33" incLanes="merge_0 merge_1 merge_2" intLanes=":J2_0_0 :J2_0_1" shape="696.32,162.96 699.03,157.17 696.60,155.11 696.02,154.01 695.43,152.91 694.51,151.89 692.94,150.97 689.24,159.83">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="R" type="dead_end" x="240.00" y="40.00" incLanes="" intLanes="" shape="240.00,40.00 236.83,40.42"/>

    <connection from="main_in" to="merge" fromLane="0" toLane="1" via=":J1_1_0" dir="s" state="M"/>
    <connection from="main_in" to="merge" fromLane="1" toLane="2" via=":J1_1_1" dir="s" state="M"/>
    <connection from="merge" to="main_out" fromLane="1" toLane="0" via=":J2_0_0" dir="s" state="M"/>
    <connection from="merge" to="main_out" fromLane="2" toLane="1" via=":J2_0_1" dir="s" state="M"/>
    <connection from="ramp_in" to="merge" fromLane="0" toLane="0" via=":J1_0_0" dir="s" state="M"/>

    <connection from=":J1_0" to="merge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_1" to="merge" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":J1_1" to="merge" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":J2_0" to="main_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_0" to="main_out" fromLane="1" toLane="1" dir="s" state="M"/>

</net>
