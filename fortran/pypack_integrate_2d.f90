!> Settling loop and theta = 0 step for 2D scenes (SPEC sections 2-3).
!> The body is shared with the other dimension through pypack_integrate.inc.
module pypack_integrate_2d
  use, intrinsic :: ieee_arithmetic, only: ieee_is_finite
  use pypack_kinds, only: dp, pi, status_ok, status_nonfinite, status_overlap
  use pypack_params, only: settle_params, integrator_algorithm2
  use pypack_cells, only: cell_grid, neighbour_list, grid_build, neighbour_list_build
  use pypack_contact, only: normal_force, nearfield_force
  implicit none
  private
  public :: settle, compute_forces, kinetic_energy

  integer, parameter :: nd = 2   !< space dimension
  integer, parameter :: ns = 1   !< spin components

contains

  include 'pypack_integrate.inc'

end module pypack_integrate_2d
