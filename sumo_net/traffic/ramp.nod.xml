<?xml version="1.0" encoding="UTF-8"?>
<!-- The paper's merge with room to measure: 500 m of main lane upstream of the ramp
     (x = -500..0) and 500 m downstream of the ramp end (x = 180..680). The road frame
     is the paper's: x = 0 where the ramp lane starts, main-lane centre at y = 0, ramp-lane
     centre at y = -3.5 (nodes at y = 1.75, lanes 3.5 m wide); radius=0 keeps the joins
     sharp, without internal geometry. -->
<nodes>
    <node id="main_in" x="-500.0" y="1.75" type="priority" radius="0"/>
    <node id="start" x="0.0" y="1.75" type="priority" radius="0"/>
    <node id="ramp_end" x="180.0" y="1.75" type="priority" radius="0"/>
    <node id="end" x="680.0" y="1.75" type="priority" radius="0"/>
</nodes>
