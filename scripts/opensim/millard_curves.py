#!/usr/bin/env python3
"""OpenSim's own Millard2012EquilibriumMuscle curves and rigid-tendon forces,
the fixture of genu-muscle's Millard2012 strength model.

    python3 scripts/opensim/millard_curves.py [OUT_DIR]

Needs the `opensim` Python package (conda or pip). Writes to OUT_DIR
(default tests/fixtures/opensim/millard):

- curves.csv: curve,x,value,slope for OpenSim's default
  ActiveForceLengthCurve (active), the same with minimum_value 0
  (active_min0, as every muscle of the Lenhart 2015 JAM model has it),
  FiberForceLengthCurve (passive) and ForceVelocityCurve (velocity), at
  points inside and beyond every curve's ends.
- muscle.csv: a pennated Millard2012EquilibriumMuscle with a rigid tendon
  (ignore_tendon_compliance, ignore_activation_dynamics, default fiber
  damping) pulled along a slider, at muscle-tendon lengths and velocities:
  the force along the tendon, its active and passive parts (passive
  elastic and damping) and the fibre's normalised length and velocity.
"""

import math
import sys
from pathlib import Path

import opensim as osim


def curves(out):
    active = osim.ActiveForceLengthCurve()
    active0 = osim.ActiveForceLengthCurve()
    active0.setMinValue(0.0)
    passive = osim.FiberForceLengthCurve()
    velocity = osim.ForceVelocityCurve()
    lengths = [0.2, 0.4441, 0.5, 0.6, 0.7, 0.73, 0.8, 0.9, 0.95, 0.99, 1.0,
               1.01, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.8123, 2.0]
    passive_lengths = [0.8, 1.0, 1.005, 1.01, 1.02, 1.035, 1.05, 1.1, 1.2, 1.3,
                       1.4, 1.5, 1.6, 1.65, 1.7, 1.8, 2.0]
    velocities = [-1.5, -1.0, -0.95, -0.9, -0.8, -0.6, -0.4, -0.2, -0.1,
                  -0.05, -0.01, 0.0, 0.01, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8,
                  0.9, 0.95, 1.0, 1.5]
    rows = ["curve,x,value,slope"]
    for name, curve, xs in [("active", active, lengths),
                            ("active_min0", active0, lengths),
                            ("passive", passive, passive_lengths),
                            ("velocity", velocity, velocities)]:
        for x in xs:
            rows.append(f"{name},{x!r},{curve.calcValue(x)!r},"
                        f"{curve.calcDerivative(x, 1)!r}")
    (out / "curves.csv").write_text("\n".join(rows) + "\n")


def muscle(out):
    f_max, l_opt, l_ts, alpha, v_max = 1000.0, 0.1, 0.2, 0.3, 10.0
    activation = 0.3
    model = osim.Model()
    body = osim.Body("block", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    joint = osim.SliderJoint("slider", model.getGround(), body)
    model.addJoint(joint)
    m = osim.Millard2012EquilibriumMuscle("m", f_max, l_opt, l_ts, alpha)
    m.setMaxContractionVelocity(v_max)
    m.set_ignore_tendon_compliance(True)
    m.set_ignore_activation_dynamics(True)
    m.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    m.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(m)
    ctrl = osim.PrescribedController()
    ctrl.addActuator(m)
    ctrl.prescribeControlForActuator("m", osim.Constant(activation))
    model.addController(ctrl)
    state = model.initSystem()
    coord = joint.getCoordinate()
    rows = ["l_mt,v_mt,activation,force_along_tendon,active_along_tendon,"
            "passive_elastic_along_tendon,damping_along_tendon,norm_length,"
            "norm_velocity"]
    for l_norm in [0.3, 0.5, 0.8, 1.0, 1.2, 1.5]:
        h = l_opt * math.sin(alpha)
        x = math.sqrt(max((l_norm * l_opt) ** 2 - h * h, 0.0))
        for v_mt in [-0.5, -0.1, 0.0, 0.1, 0.5]:
            l_mt = l_ts + x
            coord.setValue(state, l_mt, False)
            coord.setSpeedValue(state, v_mt)
            model.realizeDynamics(state)
            rows.append(",".join(repr(v) for v in [
                m.getLength(state), m.getLengtheningSpeed(state), activation,
                m.getTendonForce(state),
                m.getActiveFiberForceAlongTendon(state),
                m.getPassiveFiberElasticForceAlongTendon(state),
                m.getPassiveFiberDampingForceAlongTendon(state),
                m.getNormalizedFiberLength(state),
                m.getNormalizedFiberVelocity(state)]))
    (out / "muscle.csv").write_text("\n".join(rows) + "\n")


def main():
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/opensim/millard")
    out.mkdir(parents=True, exist_ok=True)
    curves(out)
    muscle(out)


if __name__ == "__main__":
    main()
