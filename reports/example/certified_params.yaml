viscert_follower:
  ros__parameters:
    L_s: 4.0
    alpha: 0.5235987755982988
    cell_names: ["hall", "shaft"]
    cell_verdict: ["certified", "certified"]
    cell_w_LM: [0.3, 0.08775964834309495]
    certified: true
    eps_r: 0.020233984709562974
    gamma: 0.0
    k1: 0.9987999999999754
    k2: 1.1459155902701625
    law: "los"
    map_digest: "sha256:01750358af72374c9cbc490772812e89289b2be0d63aa0501fa6c5efc9d9eb4d"
    map_name: "L-corridor"
    r_0: 0.2
    r_d: 1.5
    turn_R_L: [3.41842755371073]
    turn_index: [0]
    u_LM: 0.5
    verdict: "certified"
    w_LM: 0.3
