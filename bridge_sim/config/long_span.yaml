# Test bridge (issue 13): a long cable-dominated span, rho2 = 4.1e-6 (the symmetric-mode
# solver used to die with ZeroDivisionError below rho2 ~ 1e-4). Invented but plausible:
# a 1400 m main span, sag 1/10, heavy deck and cables. All four lowest modes gallop
# within 4 % of each other (52.3 ... 54.4 m/s): single-mode theory holds only just past
# Uc. Critical mode antisymmetric 1 (omega~ 6.28), subcritical.
bridge:
  span: 1400.0          # l [m]
  EbIb: 3.0e9          # deck bending stiffness [N m^2]
  EcAc: 1.8e11         # cable axial stiffness [N]
  mb: 16000.0           # deck mass [kg/m]
  mc: 6000.0            # cable mass [kg/m]
  sag: 140.0            # cable sag d [m]
  eta_b: 0.01        # deck Kelvin-Voigt damping [s]
  ce_b: 400.0          # deck external damping [N s/m^2]
  eta_c: 0.0005       # cable Kelvin-Voigt damping [s]
  ce_c: 50.0           # cable external damping [N s/m^2]
  depth: 4.0           # deck depth D (normal to the wind) [m]
  A1: -3.47            # quasi-steady coefficient of (v_t/U) [1], 2:1 rectangle
  A3: -490.25          # coefficient of (v_t/U)^3 [1]
  A5: 44744.21         # coefficient of (v_t/U)^5 [1]
  air_density: 1.25    # rho_a [kg/m^3]
  strouhal: 0.06       # Strouhal number [1]
  width: 31.0           # deck width b (along the wind) [m]
  g: 9.81              # gravity [m/s^2]
