viscert_follower:
  ros__parameters:
    L_s: 4.0
    alpha: 0.5235987755982988
    cell_names: ["hall", "shaft"]
    cell_verdict: ["certified", "certified"]
    cell_w_LM: [0.3, 0.09135245988442353]
    certified: true
    eps_r: 0.020209703927779002
    gamma: 0.0
    k1: 0.9999999999999757
    k2: 1.145915590270256
    law: "los"
    map_digest: "sha256:fe8cf3f604ed36a0ab9e2bd3b2545e2c17119ac33ec034caa89272c8a7f4f6cf"
    map_name: "L-corridor"
    r_0: 0.2
    r_d: 1.5
    turn_R_L: [3.2839838180553786]
    turn_index: [0]
    u_LM: 0.5
    verdict: "certified"
    w_LM: 0.3
