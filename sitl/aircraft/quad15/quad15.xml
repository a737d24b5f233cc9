<?xml version="1.0"?>
<!-- clipswarm show quad: a 1.5 kg X-frame multirotor (F450 class).
     Rotor thrusts are external forces driven by fcs/rotor-thrust-n[i] in newtons (JSBSim wants lbf, hence
     x 0.224809); the rotors' drag torque is one body yaw moment fcs/yaw-moment-nm (N m -> lbf ft x 0.737562).
     Rotor order is ArduPilot's quad X: 0 front-right, 1 back-left, 2 front-left, 3 back-right.
     Structural frame: x aft, y right, z up (metres). Drag: an isotropic bluff-body drag on airspeed, so wind pushes it. -->
<fdm_config name="quad15" version="2.0" release="BETA">
  <fileheader>
    <author>clipswarm</author>
    <description>1.5 kg show quadcopter for the clipswarm SITL</description>
  </fileheader>
  <metrics>
    <wingarea unit="M2">0.05</wingarea>
    <wingspan unit="M">0.45</wingspan>
    <chord unit="M">0.11</chord>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </metrics>
  <mass_balance>
    <ixx unit="KG*M2">0.019</ixx>
    <iyy unit="KG*M2">0.019</iyy>
    <izz unit="KG*M2">0.025</izz>
    <emptywt unit="KG">1.5</emptywt>
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>
  <ground_reactions>
    <contact type="STRUCTURE" name="foot0">
      <location unit="M"><x>-0.15</x><y>0.15</y><z>-0.10</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">600</spring_coeff>
      <damping_coeff unit="N/M/SEC">15</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="foot1">
      <location unit="M"><x>0.15</x><y>-0.15</y><z>-0.10</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">600</spring_coeff>
      <damping_coeff unit="N/M/SEC">15</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="foot2">
      <location unit="M"><x>-0.15</x><y>-0.15</y><z>-0.10</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">600</spring_coeff>
      <damping_coeff unit="N/M/SEC">15</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="foot3">
      <location unit="M"><x>0.15</x><y>0.15</y><z>-0.10</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">600</spring_coeff>
      <damping_coeff unit="N/M/SEC">15</damping_coeff>
    </contact>
  </ground_reactions>
  <propulsion/>
  <external_reactions>
    <property value="0">fcs/rotor-thrust-n[0]</property>
    <property value="0">fcs/rotor-thrust-n[1]</property>
    <property value="0">fcs/rotor-thrust-n[2]</property>
    <property value="0">fcs/rotor-thrust-n[3]</property>
    <property value="0">fcs/yaw-moment-nm</property>
    <force name="rotor0_front_right" frame="BODY">
      <function><product><property>fcs/rotor-thrust-n[0]</property><value>0.224809</value></product></function>
      <location unit="M"><x>-0.16</x><y>0.16</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor1_back_left" frame="BODY">
      <function><product><property>fcs/rotor-thrust-n[1]</property><value>0.224809</value></product></function>
      <location unit="M"><x>0.16</x><y>-0.16</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor2_front_left" frame="BODY">
      <function><product><property>fcs/rotor-thrust-n[2]</property><value>0.224809</value></product></function>
      <location unit="M"><x>-0.16</x><y>-0.16</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor3_back_right" frame="BODY">
      <function><product><property>fcs/rotor-thrust-n[3]</property><value>0.224809</value></product></function>
      <location unit="M"><x>0.16</x><y>0.16</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor_drag_torque" frame="BODY">
      <function><product><property>fcs/yaw-moment-nm</property><value>0.737562</value></product></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
  </external_reactions>
  <aerodynamics>
    <axis name="DRAG">
      <function name="aero/force/drag">
        <description>bluff-body drag, CD 1.0 on 0.05 m2</description>
        <product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><value>1.0</value></product>
      </function>
    </axis>
    <axis name="SIDE"><function name="aero/force/side"><value>0</value></function></axis>
    <axis name="LIFT"><function name="aero/force/lift"><value>0</value></function></axis>
  </aerodynamics>
</fdm_config>
