"""Default resource bounds that commands state in ``--help`` and libraries enforce (a leaf, so
registering a command imports nothing heavy)."""

MAX_PARTICLES = 20_000  # default cap on disks per RVE (--max-particles); the validation box
                        # of docs/method.md is 13 500
MAX_SPECS = 10_000      # default cap on a campaign's RVEs (`campaign plan --max-specs`)
LEASE_S = 30.0          # default lease of a running job, s; renewed every LEASE_S / 4
MAX_CELLS = 1_000_000   # defaults of `fvm run --max-cells / --max-steps / --max-memory`
MAX_STEPS = 1_000_000
MAX_MEMORY_GIB = 8.0
MAX_RVE_STEPS = 20_000_000  # default step budget of one RVE (--max-steps), DEM steps in all;
                            # the estimates (relaxation cap included): a default 500-disk RVE
                            # 0.4 M, one of MAX_PARTICLES disks at the method's wall speed all
                            # the way 3.2 M
