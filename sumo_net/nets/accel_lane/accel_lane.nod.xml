<?xml version="1.0" encoding="UTF-8"?>
<!-- A long straight merge: a one-lane main road, a straight one-lane ramp meeting it at a
     shallow angle at J1, a 300 m acceleration lane beside the main lane (edge "merge",
     two lanes), then one lane again after J2. Built by plain netconvert (no options). -->
<nodes>
    <node id="A" x="0.0" y="0.0"/>
    <node id="R" x="100.0" y="-30.0"/>
    <node id="J1" x="300.0" y="0.0"/>
    <node id="J2" x="600.0" y="0.0"/>
    <node id="B" x="800.0" y="0.0"/>
</nodes>
