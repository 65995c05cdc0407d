# Peano-HASEL stack, published parameters.
# Geometry: Kellaris et al., "An analytical model for the design of Peano-HASEL
# actuators with drastically improved performance", Extreme Mechanics Letters 29
# (2019) 100449. PH model: Yeh et al. 2022. Values as reported by the ETH Zurich
# Soft Robotics Lab's MadhavL/PH-HASEL-Python (parameters only; no code or data of
# that repository is used): 14 pouches, L_p 138.0 mm and L_e 69.2 mm in total
# (9.86 mm and 4.94 mm per pouch), w 90.25 mm, film t 15 um, eps_r 3.15; moving
# mass 0.170 kg (155 g load + 14.9 g actuator); k 458.18 N/m, b 3.1737e-4 N*m*s,
# r 5.56e7 ohm, identified by them on one 5.5 kV pulse.
# Our choices (docs/model.md, "Families"), not published: C_0 (parasitic
# capacitance, 1 % of the fully zipped 5.8 nF; it keeps V = Q/C finite at rest and
# does not change the force) and k_lim (stiffness of the zipping limits).
# eps0 is the physical constant (their code uses 8.85e-12).
family: peano
source: published (Kellaris 2019 geometry, Yeh 2022 model, MadhavL/PH-HASEL-Python values)
n_pouches: 14
L_p: 0.00986
L_e: 0.00494
w: 0.09025
t: 1.5e-05
eps_r: 3.15
eps0: 8.854e-12
C_0: 5.8e-11
m: 0.170
g: 9.81
k: 458.18
b: 0.00031737
r: 5.56e+07
k_lim: 1.0e+05
