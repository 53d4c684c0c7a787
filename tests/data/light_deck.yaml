# Test bridge (issue 30): a very light deck, mass ratio m / (rho_a D^2) = 125 / 1.25 = 100
# (the case study's is 876). Chosen as the case study's span, sag and section with the
# deck 8.7 times lighter (mb 105, mc 20 kg/m), both stiffnesses scaled with the mass (so
# rho2 and Lambda2, hence the mode shapes and omega~ = 8.78, are the case study's) and
# somewhat more external damping (ce_b 80, ce_c 9 N s/m^2: dampers on a light deck).
# Structural damping ratio 16.4 %, A1 Uc = 41.7 m/s, U* = 31.7 m/s: the aerodynamic
# damping is strong (J_c / omega = 5.8 on the cycle): the old step (omega dt = 0.088)
# put the cycle on the scheme's second-order branch, and the first-order MSM sits up to
# 0.5 % below the converged FD at validate's highest winds.
bridge:
  span: 195.0          # l [m]
  EbIb: 2.74e8         # deck bending stiffness [N m^2]
  EcAc: 5.42e8         # cable axial stiffness [N]
  mb: 105.0            # deck mass [kg/m]
  mc: 20.0             # cable mass [kg/m]
  sag: 19.5            # cable sag d [m]
  eta_b: 0.0044        # deck Kelvin-Voigt damping [s]
  ce_b: 80.0           # deck external damping [N s/m^2]
  eta_c: 0.00022       # cable Kelvin-Voigt damping [s]
  ce_c: 9.0            # cable external damping [N s/m^2]
  depth: 1.0           # deck depth D (normal to the wind) [m]
  A1: -3.47            # quasi-steady coefficient of (v_t/U) [1], 2:1 rectangle
  A3: -490.25          # coefficient of (v_t/U)^3 [1]
  A5: 44744.21         # coefficient of (v_t/U)^5 [1]
  air_density: 1.25    # rho_a [kg/m^3]
  strouhal: 0.06       # Strouhal number [1]
  width: 2.0           # deck width b (along the wind) [m]
  g: 9.81              # gravity [m/s^2]
