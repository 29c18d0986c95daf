"""Format-neutral descriptions of a musculoskeletal model (the bottom layer).

- :mod:`~biomech.spec.model`: :class:`ModelSpec` and its bodies, joints, coordinates, couplers, markers;
- :mod:`~biomech.spec.functions`: OpenSim's scalar functions (value and two derivatives);
- :mod:`~biomech.spec.paths`, :mod:`~biomech.spec.wrap_surfaces`: muscle path points and wrap surfaces;
- :mod:`~biomech.spec.muscle_parameters`: :class:`MuscleParameters`, one array per property;
- :mod:`~biomech.spec.forces`: actuators, other force elements, contact geometry;
- :mod:`~biomech.spec.transforms`: OpenSim's rotation convention as 4x4 transforms.

No file format lives here: :mod:`biomech.io` turns files into these objects and back. This
package imports nothing of biomech but the leaf modules (errors, version).
"""
