# Flutter clearance over the Goland wing's variations (CS-25.629): the flutter point over a grid
# of mass per length and torsional stiffness GJ; U_F in the table, the boundary in the plots.
campaign: goland-flutter-clearance
config: ../config/goland.yaml
compute: flutter
settings:
  method: statespace
cases:
  product:
    mass_per_length: {from: 30.0, to: 42.0, n: 7}
    torsional_stiffness: {from: 0.8e6, to: 1.2e6, n: 7}
