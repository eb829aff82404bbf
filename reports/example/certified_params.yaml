viscert_follower:
  ros__parameters:
    L_s: 4.0
    alpha: 0.5235987755982988
    cell_names: ["hall", "shaft"]
    cell_verdict: ["certified", "certified"]
    cell_w_LM: [0.3, 0.09591894518797929]
    certified: true
    gamma: 0.0
    k1: 18.50038554465922
    k2: 19.999999982251197
    law: "los"
    map_digest: "sha256:e74c8b5b33263bdb9030c8f9d2c7dd3b5db399c5502e43e89836971ac5a633ac"
    map_name: "L-corridor"
    r_0: 0.2
    r_d: 1.5
    turn_R_L: [3.127640732621364]
    turn_index: [0]
    u_LM: 0.5
    verdict: "certified"
    w_LM: 0.3
