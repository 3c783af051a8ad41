<?xml version="1.0" encoding="UTF-8"?>
<!-- A loop ramp: a one-lane ramp turning 270 degrees clockwise (radius 40 m), then straight
     for 200 m into junction J1, where it becomes the acceleration lane of a two-lane main
     road; 50 m after J1 the main road curves left (radius 600 m) and the acceleration lane
     ends at J2 on the curve (the loop sampled every 15 degrees, the arc every 25 m).
     Built by plain netconvert (no options): offsets normalised, junction-internal lanes kept. -->
<nodes>
    <node id="A" x="0.00" y="0.00"/>
    <node id="R" x="240.00" y="-70.00"/>
    <node id="J1" x="400.00" y="0.00"/>
    <node id="J2" x="692.83" y="51.33"/>
    <node id="B" x="858.98" y="160.99"/>
</nodes>
