# Captive blow test: one main ballast tank of the default boat blown at half aperture for 30 s,
# the hull held at 100 m, as on a test rig used to size bottles, valves and flood ports.
#
# The tank is tank 2 (forward port) of scenarios/vessels/generic_70m.yaml. Its sizes are
# PLACEHOLDERS sized by hand for a boat of this class
# (docs/vessel.md, "Tanks and air"); they are not the values of any real boat.
name: blow_test
description: Captive blow of one 55 m^3 main ballast tank at 100 m, blow valve at 0.5 for 30 s.

environment:
  sea_density_kg_m3: 1025.0        # Font et al. 2011, §2 (typical sea water)
  gravity_m_s2: 9.81               # Font et al. 2011, §2
  atmospheric_pressure_bar: 1.01325  # ISO 2533 standard atmosphere
  water_temperature_K: 288.15      # 15 degC sea; tank air isothermal at it (paper 2.1.4)

tanks:
  - name: MBT2
    centroid_m: [22.0, -2.0, 0.0]  # forward port; docs/vessel.md: +-21-29 m from CB, +-2 m off centreline
    volume_m3: 55.0                # docs/vessel.md: tanks 2-5 of 55 m^3 (300 m^3 in all)
    height_m: 5.0                  # docs/vessel.md: 5 m high
    initial_air_volume_m3: 0.55    # docs/vessel.md: initial air pocket ~1 %
    minimum_air_volume_m3: 0.1     # subopt choice: vent closes below 0.1 m^3 (docs/model.md, *Tank full*)
    flood_port:
      area_m2: 0.8                 # docs/vessel.md
      effective_area_coefficient: 0.7  # docs/vessel.md
      loss_coefficient: 1.5        # docs/vessel.md
    vent:
      area_m2: 0.05                # docs/vessel.md
      discharges_to: sea           # docs/model.md: main ballast vents to sea at the top
      discharge: {model: isentropic, coefficient: 0.6}  # docs/vessel.md: discharge coefficient 0.6
    bottle:
      volume_m3: 2.5               # docs/vessel.md: 2.5 m^3 for tanks 2-5
      pressure_bar: 250.0          # docs/vessel.md: HP air at 250 bar
      temperature_K: 288.0         # docs/vessel.md: 288 K
    blow_valve:
      throat_area_m2: 1.5e-3       # docs/vessel.md: 44 mm throat, ~45 kg/s at half aperture

motion:
  type: captive
  depth_m: 100.0                   # Font et al. 2011, §4: the paper's experiment depth

valves:
  MBT2: {blow: 0.5, vent: 0.0}     # half aperture from t = 0, vent shut (paper's scenario 1 setting)

simulation:
  duration_s: 30.0
  output_step_s: 0.1
