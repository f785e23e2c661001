"""A robot as feasctrl knows it: its spec, its scenario, its model, its gait and its contact.

The layer that the generator (``codegen``), the harness (``sim_harness``), the bench and the tests
stand on; it imports none of them.

- ``spec``: ``codegen/robots/<robot>/robot.toml``, read and validated (``load_spec``);
- ``scenario``: ``codegen/robots/<robot>/scenario.toml``, the closed-loop scenario (``load_scenario``);
- ``robot_model``: the URDF as Pinocchio loads it, locked and re-rooted (``load_robot``), with
  ``reroot``, ``relabel`` (the leg swap) and ``spatial`` (its CasADi form);
- ``trajectory``: the desired outputs y^d(t, alpha) (35);
- ``contact``: the stance sole's ZMP, normal-force and friction rows;
- ``package_path``: where a ``package://`` URDF reference points;
- ``errors``: the errors that name the file and field of a refused input.
"""
