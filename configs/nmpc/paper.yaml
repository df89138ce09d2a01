# The paper's NMPC (Papadimitriou et al., ECC 2021; docs/model.md, section 9), as faithful as the
# paper allows. Only the differences from exact.yaml are stated here; every other key (horizon,
# ts, the paper's weights, solver options, ...) comes from it.
extends: exact.yaml

formulation: paper           # paper: centre-in-opening and width products of [h]_+ (penalty form)
solver: fatrop               # fatrop | ipopt | panoc (alpaqa, the paper's method) | rti; docs/nmpc.md

weights:
  centre_radius: 1.0         # m: Qc is on while the vehicle is this close to the entrance centre

paper:
  fold_horizon: true         # u_r's arms fold to the opening's width while the previous plan
                             #    reaches the d_safe ball of a passable opening, X otherwise: the
                             #    paper's u_r is always X, and the plan that stops on the ball is
                             #    then the cheaper one once the vehicle has slowed, so it parks
                             #    (docs/model.md, 9.6) [choice]
  fold_margin: 0.0           # m: the folded u_r spans the opening exactly, as far as the width
                             #    constraint needs

exact:
  margin: 0.003              # unused by the paper formulation
