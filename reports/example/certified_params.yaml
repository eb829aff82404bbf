viscert_follower:
  ros__parameters:
    L_s: 4.0
    alpha: 0.5235987755982988
    bearing_noise_rad: 0.0
    cell_names: ["hall", "shaft"]
    cell_verdict: ["certified", "certified"]
    cell_w_LM: [0.3, 0.09359552512949769]
    certified: true
    eps_r: 0.015381790628658049
    gamma: 0.0
    k1: 0.9987999999999582
    k2: 1.9524651472509442
    latency_s: 0.0
    law: "los-measured"
    map_digest: "sha256:2b85ee07afc1048d4ce2c61f958c6b0cfa0ab52f1a14b6a864e69f2e516d76df"
    map_name: "L-corridor"
    r_0: 0.2
    r_d: 1.5
    range_noise_m: 0.0
    sample_period_s: 0.0
    turn_R_L: [3.205281444651584]
    turn_index: [0]
    u_LM: 0.5
    verdict: "certified"
    w_LM: 0.3
