# The paper's NMPC (Papadimitriou et al., ECC 2021; docs/model.md, section 9), as faithful as the
# paper allows. Only the differences from exact.yaml are stated here; every other key (horizon,
# ts, the paper's weights, solver options, ...) comes from it.
extends: exact.yaml

formulation: paper           # paper: centre-in-opening and width products of [h]_+ (penalty form)
solver: fatrop               # fatrop | ipopt | panoc (alpaqa, the paper's method) | rti; docs/nmpc.md

weights:
  centre_radius: 1.0         # m: Qc is on while the vehicle is this close to the entrance centre

paper:
  fold_distance: 1.5         # m: within this distance of a passable opening u_r's arms fold to fit
                             #    it. 0 = the paper's literal u_r (always X), which parks in front
                             #    of the wall (a local minimum of the paper's problem): [choice]

exact:
  margin: 0.003              # unused by the paper formulation
