# Test bridge (issue 30): a short stiff span. 80 m span with a 1/10 sag (8 m), a stiff
# deck (EbIb 3e9 N m^2: rho2 = 0.82, the case study's 0.024) of 350 kg/m plus 50 kg/m of
# cable, a lightly damped steel footbridge-like section (ce_b 30, ce_c 3 N s/m^2,
# Kelvin-Voigt 1 ms), the case study's 2:1 rectangle. Critical mode symmetric 1 at
# 3.2 Hz (omega~ = 51.5: the time step is 5.8 times finer than the case study's).
bridge:
  span: 80.0           # l [m]
  EbIb: 3.0e9          # deck bending stiffness [N m^2]
  EcAc: 2.0e9          # cable axial stiffness [N]
  mb: 350.0            # deck mass [kg/m]
  mc: 50.0             # cable mass [kg/m]
  sag: 8.0             # cable sag d [m]
  eta_b: 0.001         # deck Kelvin-Voigt damping [s]
  ce_b: 30.0           # deck external damping [N s/m^2]
  eta_c: 0.00005       # cable Kelvin-Voigt damping [s]
  ce_c: 3.0            # cable external damping [N s/m^2]
  depth: 1.0           # deck depth D (normal to the wind) [m]
  A1: -3.47            # quasi-steady coefficient of (v_t/U) [1], 2:1 rectangle
  A3: -490.25          # coefficient of (v_t/U)^3 [1]
  A5: 44744.21         # coefficient of (v_t/U)^5 [1]
  air_density: 1.25    # rho_a [kg/m^3]
  strouhal: 0.06       # Strouhal number [1]
  width: 2.0           # deck width b (along the wind) [m]
  g: 9.81              # gravity [m/s^2]
