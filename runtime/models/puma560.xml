<!--
  PUMA 560, bare arm (no tool): base on the floor, pedestal, six links, a `flange` site.

  Kinematics: Corke's standard DH (robotics-toolbox-matlab mdl_puma560.m) with the
  pedestal of the Python toolbox, d1 = 0.67183 m, so that the base frame is on the floor.
  Body i's frame IS DH frame i (the distal end of link i); its pose in body i-1 at
  q = 0 is Tz(d_i) Tx(a_i) Rx(alpha_i), and joint i turns about z_{i-1} through
  o_{i-1}, written in body i's frame (pos = -Rx(alpha)^T (a, 0, d),
  axis = Rx(alpha)^T z). Hence MuJoCo's qpos[i] is the DH joint angle theta_i, and the
  named PUMA configurations (qz, qr, qs, qn) mean what they mean in the literature.

  Dynamics: Armstrong-Khatib-Burdick 1986 (see /work/shared/reference/puma560.md):
  mass, COM and principal inertia of link i in DH frame i; armature = G^2 Jm
  (joint side); viscous friction = G^2 B (damping) and Coulomb friction = |G| Tc
  (frictionloss). Two published inertias are rejected by MuJoCo and changed HERE ONLY
  (comments at each changed value); the controller model (runtime/model.py) restores
  the published values. See docs/model.md.

  Coulomb friction is asymmetric in the data (Tc+ != Tc-); MuJoCo's frictionloss is
  symmetric: each joint gets the mean of |Tc+| and |Tc-| (joint side).

  Geometry is visual only (contype = conaffinity = 0): the arm never collides with
  itself or with the table; only the tool (attached by runtime/plant.py) touches.
-->
<mujoco model="puma560">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint type="hinge" limited="true"/>
    <geom contype="0" conaffinity="0" group="1" density="0"/>
    <!-- Stiff friction-loss constraint: timeconst = 2 timesteps (the safe minimum), high
         impedance, so frictionloss sticks instead of creeping. -->
    <default class="puma">
      <joint solreffriction="0.001 1" solimpfriction="0.99 0.999 0.001"/>
    </default>
  </default>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <worldbody>
    <body name="base" pos="0 0 0">
      <!-- pedestal (visual) -->
      <geom name="pedestal" type="cylinder" fromto="0 0 0 0 0 0.60" size="0.09" rgba="0.35 0.35 0.38 1"/>

      <!-- Link 1. DH: d1 = 0.67183, a1 = 0, alpha1 = +pi/2. y1 is the vertical joint-1 axis. -->
      <body name="link1" pos="0 0 0.67183" quat="0.7071067811865476 0.7071067811865476 0 0">
        <joint name="j1" class="puma" pos="0 -0.67183 0" axis="0 1 0"
               range="-2.792526803190927 2.792526803190927"
               armature="0.7840" damping="5.802" frictionloss="25.985"/>
        <!-- CHANGED for MuJoCo: published m1 = 0, I1 = diag(0, 0.35, 0) (only the vertical
             moment Iyy matters; MuJoCo rejects m = 0 and the triangle inequality fails).
             Plant: m1 = 1e-3 kg, Ixx = Izz = 0.18 (Ixx + Izz >= Iyy). Iyy = 0.35 is kept; the
             y1 axis is the joint-1 axis, so Ixx, Izz and m1 never enter the joint-1
             dynamics, and link 1's origin o1 is on that axis (m1 never enters gravity). -->
        <inertial pos="0 0 0" mass="0.001" diaginertia="0.18 0.35 0.18"/>
        <geom name="link1_col" type="cylinder" fromto="0 -0.08 0 0 0.02 0" size="0.085" rgba="0.85 0.85 0.82 1"/>
        <geom name="shoulder" type="cylinder" fromto="0 0 -0.09 0 0 0.24" size="0.075" rgba="0.85 0.85 0.82 1"/>

        <!-- Link 2 (upper arm). DH: d2 = 0, a2 = 0.4318, alpha2 = 0. -->
        <body name="link2" pos="0.4318 0 0" quat="1 0 0 0">
          <joint name="j2" class="puma" pos="-0.4318 0 0" axis="0 0 1"
                 range="-0.7853981633974483 3.9269908169872414"
                 armature="2.3248" damping="9.497" frictionloss="10.6175"/>
          <inertial pos="-0.3638 0.006 0.2275" mass="17.4" diaginertia="0.13 0.524 0.539"/>
          <geom name="upperarm" type="capsule" fromto="-0.4318 0 0.20 0 0 0.20" size="0.065" rgba="0.85 0.85 0.82 1"/>
          <geom name="elbow" type="cylinder" fromto="0 0 0.08 0 0 0.25" size="0.07" rgba="0.85 0.85 0.82 1"/>

          <!-- Link 3 (forearm). DH: d3 = 0.15005, a3 = 0.0203, alpha3 = -pi/2. -->
          <body name="link3" pos="0.0203 0 0.15005" quat="0.7071067811865476 -0.7071067811865476 0 0">
            <joint name="j3" class="puma" pos="-0.0203 0.15005 0" axis="0 -1 0"
                   range="-3.9269908169872414 0.7853981633974483"
                   armature="0.5769" damping="3.980" frictionloss="6.364"/>
            <!-- CHANGED for MuJoCo: published I3 = diag(0.066, 0.086, 0.0125) breaks the
                 triangle inequality (0.066 + 0.0125 < 0.086). Plant: the smallest change
                 that passes, diag(0.0685, 0.0835, 0.0150) (each moment moved by 0.0025). -->
            <inertial pos="-0.0203 -0.0141 0.070" mass="4.8" diaginertia="0.0685 0.0835 0.0150"/>
            <geom name="forearm" type="capsule" fromto="0 0 0.0 0 0 0.36" size="0.045" rgba="0.85 0.85 0.82 1"/>

            <!-- Link 4 (wrist roll). DH: d4 = 0.4318, a4 = 0, alpha4 = +pi/2. -->
            <body name="link4" pos="0 0 0.4318" quat="0.7071067811865476 0.7071067811865476 0 0">
              <joint name="j4" class="puma" pos="0 -0.4318 0" axis="0 1 0"
                     range="-1.9198621771937625 2.9670597283903604"
                     armature="0.1908" damping="0.4116" frictionloss="1.0685"/>
              <inertial pos="0 0.019 0" mass="0.82" diaginertia="1.8e-3 1.3e-3 1.8e-3"/>
              <geom name="wrist" type="sphere" size="0.045" rgba="0.55 0.55 0.6 1"/>

              <!-- Link 5 (wrist pitch). DH: d5 = 0, a5 = 0, alpha5 = -pi/2. -->
              <body name="link5" pos="0 0 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                <joint name="j5" class="puma" pos="0 0 0" axis="0 -1 0"
                       range="-1.7453292519943295 1.7453292519943295"
                       armature="0.1707" damping="0.4273" frictionloss="0.8545"/>
                <inertial pos="0 0 0" mass="0.34" diaginertia="0.3e-3 0.4e-3 0.3e-3"/>
                <geom name="wrist_pitch" type="cylinder" fromto="0 0 -0.035 0 0 0.035" size="0.03" rgba="0.55 0.55 0.6 1"/>

                <!-- Link 6 (flange). DH: d6 = 0, a6 = 0, alpha6 = 0. z6 is the tool axis. -->
                <body name="link6" pos="0 0 0" quat="1 0 0 0">
                  <joint name="j6" class="puma" pos="0 0 0" axis="0 0 1"
                         range="-4.642575810304916 4.642575810304916"
                         armature="0.1941" damping="0.2158" frictionloss="0.5545"/>
                  <inertial pos="0 0 0.032" mass="0.09" diaginertia="0.15e-3 0.15e-3 0.04e-3"/>
                  <geom name="flange_disc" type="cylinder" fromto="0 0 0.035 0 0 0.055" size="0.03" rgba="0.3 0.3 0.32 1"/>
                  <!-- The flange: where the tool is attached (runtime/plant.py, runtime/model.py).
                       Offset 0.055 m along z6 past the wrist centre o6 (a flange face; kinematic
                       only, it carries no mass). -->
                  <site name="flange" pos="0 0 0.055" size="0.01" rgba="1 0.5 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Torque motors, joint side, limited to the published maximum torques. -->
    <motor name="m1" joint="j1" gear="1" ctrlrange="-97.6 97.6" forcerange="-97.6 97.6"/>
    <motor name="m2" joint="j2" gear="1" ctrlrange="-186.4 186.4" forcerange="-186.4 186.4"/>
    <motor name="m3" joint="j3" gear="1" ctrlrange="-89.4 89.4" forcerange="-89.4 89.4"/>
    <motor name="m4" joint="j4" gear="1" ctrlrange="-24.2 24.2" forcerange="-24.2 24.2"/>
    <motor name="m5" joint="j5" gear="1" ctrlrange="-20.1 20.1" forcerange="-20.1 20.1"/>
    <motor name="m6" joint="j6" gear="1" ctrlrange="-21.3 21.3" forcerange="-21.3 21.3"/>
  </actuator>
</mujoco>
