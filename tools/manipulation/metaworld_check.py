#!/usr/bin/python3
"""Recomputes qmp's Manipulation rewards, success flags and expert actions with Meta-World's own
Python (reward_utils, the four v2 envs' evaluate_state, the four v2 policies), read from a git
checkout at the commit of sim/data/manipulation/tasks.toml, on the states that
tools/manipulation/metaworld_dump.cpp writes. Needs numpy and scipy (Debian's python3-numpy,
python3-scipy); not MuJoCo, gym or Meta-World's package: the env methods run on a stub `self`
that carries what MuJoCo would give them.

  tools/manipulation/metaworld_check.py --metaworld /path/to/Metaworld/.git --states /tmp/states.txt

Expected: reward differences around 1e-6 (float against double), no success mismatch but
drawer-open's within our 1 mm epsilon (handle error in (0.03, 0.031]), expert differences around
1e-6 (door-open's where our rise rule fires are checked against that rule and counted). Exit status 1 when anything else differs."""
import argparse
import subprocess
import sys
import types

import numpy as np
from scipy.spatial.transform import Rotation

FILES = {
    "reward_utils": "metaworld/envs/reward_utils.py",
    "door": "metaworld/envs/mujoco/sawyer_xyz/v2/sawyer_door_v2.py",
    "door_close": "metaworld/envs/mujoco/sawyer_xyz/v2/sawyer_door_close_v2.py",
    "drawer_open": "metaworld/envs/mujoco/sawyer_xyz/v2/sawyer_drawer_open_v2.py",
    "drawer_close": "metaworld/envs/mujoco/sawyer_xyz/v2/sawyer_drawer_close_v2.py",
    "action": "metaworld/policies/action.py",
    "policy": "metaworld/policies/policy.py",
    "p_door_open": "metaworld/policies/sawyer_door_open_v2_policy.py",
    "p_door_close": "metaworld/policies/sawyer_door_close_v2_policy.py",
    "p_drawer_open": "metaworld/policies/sawyer_drawer_open_v2_policy.py",
    "p_drawer_close": "metaworld/policies/sawyer_drawer_close_v2_policy.py",
}
NAMES = ["door-open", "door-close", "drawer-open", "drawer-close"]
# The door_link frame of Meta-World's handle geom (tasks.toml [geometry], w x y z).
HANDLE_QUAT_WXYZ = [0.151171, 0.690758, -0.150621, 0.690879]


def stub(name, **attrs):
    m = types.ModuleType(name)
    m.__dict__.update(attrs)
    sys.modules[name] = m
    return m


def load(name, source):
    m = types.ModuleType(name)
    sys.modules[name] = m
    exec(compile(source, name, "exec"), m.__dict__)
    return m


class SawyerXYZEnv:  # what the four envs take from their base class
    TARGET_RADIUS = 0.05  # sawyer_xyz_env.py:88

    def __init__(self, *a, **k):
        pass


class Data:  # self.data.get_joint_qpos('doorjoint')
    def __init__(self, theta):
        self.theta = theta

    def get_joint_qpos(self, name):
        return self.theta


def rises_first(obs):
    """qmp's door-open rule: hand low, in front of the door point and on its -x side: rise."""
    hand, door = obs[0:3], obs[4:7] + np.array([-0.05, 0.0, 0.0])
    return hand[0] < door[0] and hand[1] < door[1] - 0.03 and hand[2] < door[2] + 0.15


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--metaworld", required=True, help="Meta-World git directory")
    ap.add_argument("--commit", default="a98086ababc81560772e27e7f63fe5d120c4cc50")
    ap.add_argument("--states", required=True)
    args = ap.parse_args()
    src = {k: subprocess.run(["git", "-C", args.metaworld, "show", f"{args.commit}:{p}"], check=True,
                             capture_output=True, text=True).stdout for k, p in FILES.items()}

    for n in ["metaworld", "metaworld.envs", "metaworld.envs.mujoco", "metaworld.envs.mujoco.sawyer_xyz",
              "metaworld.envs.mujoco.sawyer_xyz.v2", "metaworld.policies", "gym"]:
        stub(n)
    stub("gym.spaces", Box=lambda *a, **k: None)
    stub("metaworld.envs.mujoco.sawyer_xyz.sawyer_xyz_env", SawyerXYZEnv=SawyerXYZEnv, _assert_task_is_set=lambda f: f)
    stub("metaworld.envs.asset_path_utils", full_v2_path_for=lambda p: p)
    sys.modules["metaworld.envs"].reward_utils = load("metaworld.envs.reward_utils", src["reward_utils"])
    door = load("metaworld.envs.mujoco.sawyer_xyz.v2.sawyer_door_v2", src["door"])
    envs = [door.SawyerDoorEnvV2, load("dc", src["door_close"]).SawyerDoorCloseEnvV2,
            load("do", src["drawer_open"]).SawyerDrawerOpenEnvV2, load("dcl", src["drawer_close"]).SawyerDrawerCloseEnvV2]
    load("metaworld.policies.action", src["action"])
    load("metaworld.policies.policy", src["policy"])
    policies = [load("p0", src["p_door_open"]).SawyerDoorOpenV2Policy(), load("p1", src["p_door_close"]).SawyerDoorCloseV2Policy(),
                load("p2", src["p_drawer_open"]).SawyerDrawerOpenV2Policy(), load("p3", src["p_drawer_close"]).SawyerDrawerCloseV2Policy()]
    w, x, y, z = HANDLE_QUAT_WXYZ
    handle_frame = Rotation.from_quat([x, y, z, w])

    n, succ, bad = [0] * 4, [0] * 4, [0] * 4
    d_rew, d_act, d_quat, eps_band, n_rise = [0.0] * 4, [0.0] * 4, 0.0, 0, 0
    for line in open(args.states):
        v = line.split()
        t = int(v[0])
        f = np.array(v[1:], dtype=np.float64)
        door_pos, drawer_pos, goal, hand0 = f[0:3], f[3:6], f[6:9], f[9:12]
        first_tcp, first_drawer = f[14:17], f[17:20]
        tcp, theta, a, obs = f[23:26], f[26], f[27:31], f[31:56]
        rew, ok, act = f[56], bool(int(f[57])), f[58:62]

        e = object.__new__(envs[t])
        e.data, e._target_pos, e.tcp_center = Data(theta), goal.copy(), tcp.copy()
        e.init_tcp, e.hand_init_pos, e.isV2 = first_tcp.copy(), hand0.copy(), True
        if t in (0, 1):
            e.obj_init_pos = door_pos.copy()
        elif t == 2:
            e.obj_init_pos, e.maxDist = drawer_pos.copy(), 0.2
        else:  # drawer-close's _get_pos_objects at reset: the drawer point + (0, 0, 0.05)
            e.obj_init_pos, e.maxDist = first_drawer + np.array([0.0, 0.0, 0.05]), 0.15
        r, info = e.evaluate_state(obs.copy(), a.copy())
        r = float(np.asarray(r).reshape(-1)[0])
        n[t] += 1
        succ[t] += ok
        d_rew[t] = max(d_rew[t], abs(r - rew))
        if bool(info["success"]) != ok:
            if t == 2 and ok and 0.03 < info["obj_to_target"] <= 0.031:
                eps_band += 1  # our epsilon at the drawer's joint limit
            else:
                bad[t] += 1
        # The v2.0.0 door-close policy reads the goal as obs[-3:]: Meta-World's obs ends with it.
        pa = policies[t].get_action(obs[:21].copy() if t == 1 else obs.copy())
        if t == 0 and rises_first(obs):  # our one rule before Meta-World's chain (tasks.cpp)
            pa = np.array([0.0, 0.0, 25.0 * (obs[6] + 0.2 - obs[2]), 1.0])
            n_rise += 1
        d_act[t] = max(d_act[t], float(np.max(np.abs(pa - act))))
        qd = obs[7:11] if t in (0, 1) else obs[14:18]
        want = Rotation.from_matrix((Rotation.from_rotvec([0, 0, theta]) * handle_frame).as_matrix()).as_quat()
        d_quat = max(d_quat, float(np.max(np.abs(want - qd))))

    failed = False
    for t in range(4):
        print(f"{NAMES[t]:13s} {n[t]} states, {succ[t]} successes: max |reward diff| {d_rew[t]:.3g}, "
              f"success mismatches {bad[t]}, max |expert action diff| {d_act[t]:.3g}")
        failed |= d_rew[t] > 1e-4 or bad[t] > 0 or d_act[t] > 1e-4
    print(f"drawer-open successes inside our epsilon only: {eps_band}")
    print(f"door-open states where our rise rule replaces Meta-World's chain: {n_rise}")
    print(f"door quaternion against scipy's from_matrix: max diff {d_quat:.3g}")
    failed |= d_quat > 1e-5
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
