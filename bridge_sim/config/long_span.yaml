# Test bridge (issue 13): a long cable-dominated span, rho2 = 2.0e-6 (the symmetric-mode
# solver used to die with ZeroDivisionError below rho2 ~ 1e-4). Invented but plausible:
# a 1400 m main span, sag 1/20, heavy deck and cables, soft-ish cables (Lambda2 = 31.8 <
# 4 pi^2), so symmetric 1 (omega~ 5.85) is below antisymmetric 1 and gallops first,
# subcritical, Uc = 67.1 m/s. Why not antisymmetric 1: on a string-like span omega(A3) =
# 3 omega(A1) almost exactly (3.0006 at rho2 = 4e-6), the cubic aerodynamic force of an
# A1 cycle drives A3 at resonance (1.5-6 % of A1 in the FD model) and the FD amplitude
# exceeds the single-mode MSM by 0.5-3 %: a limitation of one-mode theory that
# `bridge-sim analyze` flags as a 3:1 internal resonance. Here 3 omega(S1) = 17.5 is 11 %
# from the nearest symmetric mode (S3, 15.75).
bridge:
  span: 1400.0          # l [m]
  EbIb: 3.0e9          # deck bending stiffness [N m^2]
  EcAc: 1.5e11         # cable axial stiffness [N]
  mb: 16000.0           # deck mass [kg/m]
  mc: 6000.0            # cable mass [kg/m]
  sag: 70.0             # cable sag d [m]
  eta_b: 0.01        # deck Kelvin-Voigt damping [s]
  ce_b: 400.0          # deck external damping [N s/m^2]
  eta_c: 0.01         # cable Kelvin-Voigt damping [s]
  ce_c: 50.0           # cable external damping [N s/m^2]
  depth: 4.0           # deck depth D (normal to the wind) [m]
  A1: -3.47            # quasi-steady coefficient of (v_t/U) [1], 2:1 rectangle
  A3: -490.25          # coefficient of (v_t/U)^3 [1]
  A5: 44744.21         # coefficient of (v_t/U)^5 [1]
  air_density: 1.25    # rho_a [kg/m^3]
  strouhal: 0.06       # Strouhal number [1]
  width: 31.0           # deck width b (along the wind) [m]
  g: 9.81              # gravity [m/s^2]
