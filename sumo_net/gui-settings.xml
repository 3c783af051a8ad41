<?xml version="1.0" encoding="UTF-8"?>
<!-- sumo-gui view for the ramp: whole road in view, vehicles drawn as boxes with their ids.
     POIs show their PARAM_TEXT parameter as text: `rampctl replay` writes the phase and C_AV there. -->
<viewsettings>
    <scheme name="ramp">
        <background backgroundColor="white" showGrid="0"/>
        <vehicles vehicleMode="0" vehicleQuality="2" vehicle_minSize="1" vehicle_exaggeration="1"
                  showBlinker="1" vehicleName_show="1" vehicleName_size="40" vehicleName_color="0,0,0"/>
        <pois poiTextParam="PARAM_TEXT" poiText_show="1" poiText_size="60" poiText_color="0,0,0"
              poiText_constantSize="1"/>
    </scheme>
    <viewport zoom="400" x="125" y="-1.75" angle="0"/>
    <delay value="0"/>
</viewsettings>
