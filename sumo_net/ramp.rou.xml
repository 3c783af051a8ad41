<?xml version="1.0" encoding="UTF-8"?>
<!-- scenario paper: ramp 200 veh/h, main 100 veh/h, poisson arrivals -->
<routes>
    <vType id="human" length="4.5" width="2" minGap="2.5" maxSpeed="33" accel="2.6" decel="4.5" emergencyDecel="9.0" carFollowModel="Krauss" laneChangeModel="LC2013" sigma="0.5" tau="1" speedFactor="normc(1,0.1,0.2,2.0)" color="0.8,0.8,0.8"/>
    <vType id="av" length="4.5" width="2" minGap="2.5" maxSpeed="33" accel="2.6" decel="4.5" emergencyDecel="9.0" carFollowModel="Krauss" laneChangeModel="LC2013" sigma="0" speedFactor="1.32" lcStrategic="-1" color="1,0,0"/>
    <vType id="av_sumo" length="4.5" width="2" minGap="2.5" maxSpeed="33" accel="2.6" decel="4.5" emergencyDecel="9.0" carFollowModel="Krauss" laneChangeModel="LC2013" sigma="0" speedFactor="1.056" color="1,0,0"/>
    <route id="ramp_route" edges="E0 E1"/>
    <flow id="ramp" type="human" route="ramp_route" begin="0" end="70" period="exp(0.05555555556)" departLane="0" departPos="base" departSpeed="max"/>
    <flow id="main" type="human" route="ramp_route" begin="0" end="70" period="exp(0.02777777778)" departLane="1" departPos="base" departSpeed="max"/>
</routes>
