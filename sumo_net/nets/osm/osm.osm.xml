<?xml version="1.0" encoding="UTF-8"?>
<!-- An OSM-style extract written for the tests: a two-lane motorway, a curved one-lane
     slip road joining it at node 3, three lanes (the acceleration lane) from there to
     node 5, then two. Node positions are metres from (52.5 N, 13.4 E). -->
<osm version="0.6" generator="hand">
  <node id="1" version="1" lat="52.5000000" lon="13.4000000"/>
  <node id="2" version="1" lat="52.5000449" lon="13.4029513"/>
  <node id="3" version="1" lat="52.5000000" lon="13.4059025"/>
  <node id="4" version="1" lat="52.5000000" lon="13.4066404"/>
  <node id="5" version="1" lat="52.4999551" lon="13.4103295"/>
  <node id="6" version="1" lat="52.4998203" lon="13.4132807"/>
  <node id="10" version="1" lat="52.4989220" lon="13.4022135"/>
  <node id="11" version="1" lat="52.4993712" lon="13.4038367"/>
  <node id="12" version="1" lat="52.4997754" lon="13.4050172"/>
  <way id="100" version="1">
    <nd ref="1"/>
    <nd ref="2"/>
    <nd ref="3"/>
    <tag k="highway" v="motorway"/>
    <tag k="lanes" v="2"/>
    <tag k="oneway" v="yes"/>
    <tag k="maxspeed" v="90"/>
    <tag k="name" v="A 100"/>
  </way>
  <way id="101" version="1">
    <nd ref="3"/>
    <nd ref="4"/>
    <nd ref="5"/>
    <tag k="highway" v="motorway"/>
    <tag k="lanes" v="3"/>
    <tag k="oneway" v="yes"/>
    <tag k="maxspeed" v="90"/>
    <tag k="name" v="A 100"/>
  </way>
  <way id="102" version="1">
    <nd ref="5"/>
    <nd ref="6"/>
    <tag k="highway" v="motorway"/>
    <tag k="lanes" v="2"/>
    <tag k="oneway" v="yes"/>
    <tag k="maxspeed" v="90"/>
    <tag k="name" v="A 100"/>
  </way>
  <way id="200" version="1">
    <nd ref="10"/>
    <nd ref="11"/>
    <nd ref="12"/>
    <nd ref="3"/>
    <tag k="highway" v="motorway_link"/>
    <tag k="lanes" v="1"/>
    <tag k="oneway" v="yes"/>
    <tag k="maxspeed" v="90"/>
  </way>
</osm>
