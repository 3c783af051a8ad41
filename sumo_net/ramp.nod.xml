<?xml version="1.0" encoding="UTF-8"?>
<!-- Two-lane ramp. Nodes at y=1.75 put the main-lane centre at y=0 and the ramp-lane
     centre at y=-3.5 (lanes are 3.5 m wide, lane 0 is the rightmost). radius=0 keeps the
     lane drop at x=180 sharp, without internal geometry. -->
<nodes>
    <node id="start" x="0.0" y="1.75" type="priority" radius="0"/>
    <node id="ramp_end" x="180.0" y="1.75" type="priority" radius="0"/>
    <node id="end" x="250.0" y="1.75" type="priority" radius="0"/>
</nodes>
