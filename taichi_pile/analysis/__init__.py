"""Measurements on snapshots (numpy only): the pile's structure, contacts, forces and events.

Every function takes `Snapshot` objects (see io/snapshot.py) and returns plain numbers, numpy
arrays or small dataclasses; `analyze(snap)` and `analyze_run(run)` gather everything into a
JSON-serialisable dict. The methods and their defaults are documented in docs/analysis.md.

Conventions: the floor is y = 0; lengths in m, forces in N, angles in degrees. "The pile" is the
largest group of discs connected by disc-disc contacts (`pile_mask`): discs splashed away and
the disc still falling from the drop point are not part of it and are left out of every measure
of the pile's structure.

The modules, lowest first: envelope (the upper envelope of a set of discs), pile (which discs
make the pile), surface (the pile's surface), context (PileContext: the pile and its surface,
found once per snapshot), repose (the angle of repose), packing (packing fraction, voids,
hexagonal order), base_pressure (the floor's load as a profile, and the dip under the apex),
contacts (coordination, forces, orientations), events (rearrangements between frames), stress
(each disc's Love-Weber stress and the contacts' geometry), coarse_grain (density, velocity
and stress fields on a grid), stress_files (the stress results as files), report (everything
together, the schema, the table, the JSON).
Two modules measure containers: silo (the discharge through an orifice, its steady rate, the
Beverloo fit) and drum (a rotating drum's free-surface angle, its avalanches, the flow regime).
The figures of these numbers are in taichi_pile.viz.figures and taichi_pile.viz.container_figures.
"""

from .base_pressure import (DIP_WIDTH, DIP_WIDTHS, apex_x, base_key, base_pressure, field_base_pressure,
                            floor_pressure, pressure_dip, smoothed_base_pressure)
from .coarse_grain import KERNELS, CoarseGrained, CoarseGrainError, coarse_grain
from .contacts import (contact_angles, contact_modes, coordination, fabric_tensor, normal_force_distribution,
                       orientation_distribution)
from .context import PileContext
from .drum import (REGIMES, AngleSeries, Avalanche, DrumAnalysis, SurfaceAngle, analyze_drum, detect_avalanches,
                   drum_statistics, free_surface_angle, moved_discs, surface_angles)
from .envelope import Surface, upper_envelope
from .events import COUNTED_KINDS, EVENT_KINDS, Event, EventParams, detect_events, event_summary, merge_events
from .packing import (Packing, hexagonal_order, packing, packing_fraction, psi6, void_histogram,
                      void_size_distribution)
from .pile import components, contact_components, discs_apart_from_pile, near_pairs, pile_mask
from .repose import FlankFit, ReposeFit, angle_of_repose, fit_angle_of_repose, total_least_squares
from .report import (FIELDS, SCHEMA, TABLE, AnalysisError, Field, aggregate, analyze, analyze_run, format_table, result_columns,
                     write_analysis)
from .silo import (STEADY_RANGE, BeverlooFit, DischargeRate, Orifice, SiloDischarge, SteadyRate, discharge,
                   discharge_rate, fit_beverloo, steady_rate)
from .stress import ContactGeometry, contact_geometry, disc_areas, principal_stresses, pressure, stress, total_virial
from .stress_files import STRESS_FILES, stress_summary, write_stress_files
from .surface import closed_profile, depth_below_surface, eroded_profile, opened_profile, surface

_components = components  # the name tests/test_analysis.py has always used
