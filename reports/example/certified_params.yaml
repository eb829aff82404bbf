viscert_follower:
  ros__parameters:
    L_s: 4.0
    alpha: 0.5235987755982988
    cell_names: ["hall", "shaft"]
    cell_verdict: ["certified", "certified"]
    cell_w_LM: [0.3, 0.08776124716591649]
    certified: true
    eps_r: 0.020209703927779002
    gamma: 0.0
    k1: 0.9999999999999755
    k2: 1.145915590270264
    law: "los"
    map_digest: "sha256:01750358af72374c9cbc490772812e89289b2be0d63aa0501fa6c5efc9d9eb4d"
    map_name: "L-corridor"
    r_0: 0.2
    r_d: 1.5
    turn_R_L: [3.418365277248588]
    turn_index: [0]
    u_LM: 0.5
    verdict: "certified"
    w_LM: 0.3
