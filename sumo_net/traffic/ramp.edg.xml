<?xml version="1.0" encoding="UTF-8"?>
<!-- up: -500..0 m, the main lane upstream of the merge. E0: 0-180 m, lane 0 = ramp lane
     (ramp vehicles enter here), lane 1 = main lane. E1: 180-680 m, main lane only.
     spreadType="right" lays lanes to the right of the node line (the road's left edge). -->
<edges>
    <edge id="up" from="main_in" to="start" numLanes="1" speed="25.0" width="3.5" spreadType="right"/>
    <edge id="E0" from="start" to="ramp_end" numLanes="2" speed="25.0" width="3.5" spreadType="right"/>
    <edge id="E1" from="ramp_end" to="end" numLanes="1" speed="25.0" width="3.5" spreadType="right"/>
</edges>
