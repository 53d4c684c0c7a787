# Test bridge (issue 13): a section with A3 > 0 and A5 > 0 (d3 < 0, d5 < 0): a
# supercritical (soft) Hopf bifurcation at Uc = 34.19 m/s, no turning point u*, the
# cycle grows from zero past Uc. Structure as the case study.
bridge:
  span: 195.0          # l [m]
  EbIb: 2.4e9          # deck bending stiffness [N m^2]
  EcAc: 4.75e9         # cable axial stiffness [N]
  mb: 917.86           # deck mass [kg/m]
  mc: 177.6            # cable mass [kg/m]
  sag: 19.5            # cable sag d [m]
  eta_b: 0.0044        # deck Kelvin-Voigt damping [s]
  ce_b: 55.88          # deck external damping [N s/m^2]
  eta_c: 0.00022       # cable Kelvin-Voigt damping [s]
  ce_c: 6.29           # cable external damping [N s/m^2]
  depth: 1.0           # deck depth D (normal to the wind) [m]
  A1: -3.47            # quasi-steady coefficient of (v_t/U) [1], 2:1 rectangle
  A3: 200.0          # coefficient of (v_t/U)^3 [1]
  A5: 20000.0         # coefficient of (v_t/U)^5 [1]
  air_density: 1.25    # rho_a [kg/m^3]
  strouhal: 0.06       # Strouhal number [1]
  width: 2.0           # deck width b (along the wind) [m]
  g: 9.81              # gravity [m/s^2]
