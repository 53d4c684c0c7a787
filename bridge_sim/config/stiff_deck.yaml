# Test bridge (issue 13): a stiff deck, EbIb 28 times the case study's (rho2 = 0.67).
# Critical mode symmetric 1 with omega~ = 31.5 (the case study's 8.77): a time step tuned
# to the case study (0.01) gives a -0.9 % amplitude error here. Subcritical.
bridge:
  span: 195.0          # l [m]
  EbIb: 6.7e10          # deck bending stiffness [N m^2]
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
  A3: -490.25          # coefficient of (v_t/U)^3 [1]
  A5: 44744.21         # coefficient of (v_t/U)^5 [1]
  air_density: 1.25    # rho_a [kg/m^3]
  strouhal: 0.06       # Strouhal number [1]
  width: 2.0           # deck width b (along the wind) [m]
  g: 9.81              # gravity [m/s^2]
