viscert_follower:
  ros__parameters:
    L_s: 4.0
    alpha: 0.5235987755982988
    bearing_noise_rad: 0.0
    cell_names: ["hall", "shaft"]
    cell_verdict: ["certified", "certified"]
    cell_w_LM: [0.3, 0.0935955251294977]
    certified: true
    eps_r: 0.015381790628658049
    gamma: 0.0
    k1: 0.9987999999999582
    k2: 1.9524651472509442
    latency_s: 0.0
    law: "los-measured"
    map_digest: "sha256:d08a8830bc052660ef01e895937ad2240f682c4c7c582ef7110142df074565d0"
    map_name: "L-corridor"
    r_0: 0.2
    r_d: 1.5
    range_noise_m: 0.0
    sample_period_s: 0.0
    turn_R_L: [3.2052814446515834]
    turn_index: [0]
    u_LM: 0.5
    verdict: "certified"
    w_LM: 0.3
