<?xml version="1.0" encoding="UTF-8"?>
<!-- sumo-gui view for the ramp: whole road in view, vehicles drawn as boxes with their ids. -->
<viewsettings>
    <scheme name="ramp">
        <background backgroundColor="white" showGrid="0"/>
        <vehicles vehicleMode="0" vehicleQuality="2" vehicle_minSize="1" vehicle_exaggeration="1"
                  showBlinker="1" vehicleName_show="1" vehicleName_size="40" vehicleName_color="0,0,0"/>
    </scheme>
    <viewport zoom="400" x="125" y="-1.75" angle="0"/>
    <delay value="0"/>
</viewsettings>
