# A light footbridge (issue 24's example of a false cycle near the separatrix): 120 m
# span, MSM Uc = 31.30 m/s, U* = 24.24 m/s, unstable cycle a- = 0.300 m at 28.8 m/s
# (A3 and ce_b solved for those two figures). SI units, as in the case study's file.
bridge:
  span: 120.0          # l [m]
  EbIb: 4.0e8          # deck bending stiffness [N m^2]
  EcAc: 1.2e9          # cable axial stiffness [N]
  mb: 350.0            # deck mass [kg/m]
  mc: 60.0             # cable mass [kg/m]
  sag: 12.0            # cable sag d [m]
  eta_b: 0.002         # deck Kelvin-Voigt damping [s]
  ce_b: 25.597         # deck external damping [N s/m^2]
  eta_c: 0.0002        # cable Kelvin-Voigt damping [s]
  ce_c: 2.0            # cable external damping [N s/m^2]
  depth: 0.5           # deck depth D (normal to the wind) [m]
  A1: -3.47            # quasi-steady coefficient of (v_t/U) [1], 2:1 rectangle
  A3: -472.49          # coefficient of (v_t/U)^3 [1]
  A5: 44744.21         # coefficient of (v_t/U)^5 [1]
  air_density: 1.25    # rho_a [kg/m^3]
  strouhal: 0.06       # Strouhal number [1]
  width: 1.0           # deck width b (along the wind) [m]
  g: 9.81              # gravity [m/s^2]
