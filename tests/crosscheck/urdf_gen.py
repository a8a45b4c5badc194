"""Random URDF trees for cross-checks: branching, every joint type we
support, unaligned axes, rotated joint and inertial origins, full inertia
tensors. The same seed always gives the same file."""

import numpy as np

TYPES = ("revolute", "continuous", "prismatic", "fixed")


def _fmt(v):
    return " ".join(f"{x:.17g}" for x in v)


def random_inertia(rng):
    """A physically valid inertia tensor (triangle inequality holds)."""
    d = rng.uniform(0.2, 1.0, 3)
    principal = np.array([d[1] + d[2], d[0] + d[2], d[0] + d[1]]) * rng.uniform(0.005, 0.05)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q @ np.diag(principal) @ q.T


def random_urdf(seed, n_links=12, p_fixed=0.15, name=None):
    rng = np.random.default_rng(seed)
    name = name or f"random_tree_{seed}"
    links, joints = [], []

    def link_xml(lname, massless=False):
        if massless:
            return f'  <link name="{lname}"/>'
        m = rng.uniform(0.1, 5.0)
        inertia = random_inertia(rng)
        return (
            f'  <link name="{lname}">\n    <inertial>\n'
            f'      <origin xyz="{_fmt(rng.uniform(-0.2, 0.2, 3))}" rpy="{_fmt(rng.uniform(-np.pi, np.pi, 3))}"/>\n'
            f'      <mass value="{m:.17g}"/>\n'
            f'      <inertia ixx="{inertia[0,0]:.17g}" ixy="{inertia[0,1]:.17g}" ixz="{inertia[0,2]:.17g}" '
            f'iyy="{inertia[1,1]:.17g}" iyz="{inertia[1,2]:.17g}" izz="{inertia[2,2]:.17g}"/>\n'
            f"    </inertial>\n  </link>"
        )

    links.append(link_xml("base"))
    names = ["base"]
    for k in range(1, n_links):
        parent = names[rng.integers(0, len(names))]
        lname = f"link{k}"
        jtype = "fixed" if rng.random() < p_fixed else TYPES[rng.integers(0, 3)]
        # Joint names are shuffled so their sort order differs from file order.
        jname = f"j{rng.integers(0, 1000):03d}_{k}"
        links.append(link_xml(lname, massless=(jtype == "fixed" and rng.random() < 0.5)))
        axis = rng.normal(size=3)
        if rng.random() < 0.5:
            axis = np.eye(3)[rng.integers(0, 3)]
        axis /= np.linalg.norm(axis)
        xml = (
            f'  <joint name="{jname}" type="{jtype}">\n'
            f'    <parent link="{parent}"/>\n    <child link="{lname}"/>\n'
            f'    <origin xyz="{_fmt(rng.uniform(-0.4, 0.4, 3))}" rpy="{_fmt(rng.uniform(-np.pi, np.pi, 3))}"/>\n'
        )
        if jtype != "fixed":
            xml += f'    <axis xyz="{_fmt(axis)}"/>\n'
        if jtype in ("revolute", "prismatic"):
            xml += '    <limit lower="-1.5" upper="1.5" effort="100" velocity="10"/>\n'
        xml += "  </joint>"
        joints.append(xml)
        names.append(lname)
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(links + joints) + "\n</robot>\n"


if __name__ == "__main__":
    import sys

    print(random_urdf(int(sys.argv[1]) if len(sys.argv) > 1 else 0))
