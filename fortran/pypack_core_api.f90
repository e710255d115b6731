! The only procedures f2py sees (the extension pypack._core). Bare subroutines with
! scalars and explicit-shape arrays, sizes hidden, a final integer status; no derived
! types or module data cross the boundary. pypack/native/ calls them by keyword (the
! dummy names below), checks the inputs once and turns each status into an exception.

!> Settle one stage of nsteps steps. x, v are (nd, n) with nd = 2 or 3; w is (ns, n)
!> with rotations on (ns = 1 in 2D, 3 in 3D) and (ns, 0) with rotations off.
!> rpar and ipar hold the stage's parameters in the slots rp_* and ip_* of pypack_params
!> (settle_slots gives them to Python): among them period(k) > 0 makes lateral axis k
!> periodic (no side walls there), cylinder_radius > 0 replaces the lateral walls of a 3D
!> scene by a vertical cylinder through x = y = 0, and the last n_held particles are held
!> fixed, at rest (the active zone, docs/model.md, section 3).
!> Contact histories (Mindlin friction, rolling resistance; docs/model.md, section 2) come
!> in as the first nh columns of history_pairs (2, :): (i, j), j > 0 a particle (j /= i), j = -kind a wall (1
!> the floor, 2k and 2k + 1 the low and high plane of lateral axis k, 2 the cylinder),
!> with history_in (2 nd, nh): i's slip relative to j (nd), then the roll (nd); they go
!> out the same way in the first nh_out columns of history_out_pairs and history_out
!> (capacity columns; status_capacity if more hold a history). Without a history law
!> they are neither read nor written (nh_out = 0).
subroutine settle(x, v, w, r, nd, n, ns, nw, rpar, nrpar, ipar, nipar, progress, nke, &
                  history_pairs, history_in, nh, nhcols, nhv, capacity, steps_done, nrebuilds, &
                  max_overlap, ke, ke_step, history_out_pairs, history_out, nh_out, status)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use pypack_kinds, only: status_invalid_input, status_unsupported
  use pypack_params, only: settle_params, params_from_arrays, integrator_algorithm2, &
                           integrator_forward_euler, n_real_params, n_int_params, ip_nsteps, &
                           ip_check_every
  use pypack_contact, only: tangential_mindlin
  use pypack_integrate_2d, only: settle_2d => settle
  use pypack_integrate_3d, only: settle_3d => settle
  implicit none (type, external)
  integer(c_int), intent(in) :: nd, n, ns, nw, nrpar, nipar, nke, nh, nhcols, nhv, capacity
  real(c_double), intent(inout) :: x(nd, n), v(nd, n), w(ns, nw)
  integer(c_int), intent(in) :: history_pairs(2, nhcols)   ! f2py: at least one column
  real(c_double), intent(in) :: history_in(nhv, nhcols)
  integer(c_int), intent(out) :: history_out_pairs(2, capacity), nh_out
  real(c_double), intent(out) :: history_out(nhv, capacity)
  real(c_double), intent(in) :: r(n), rpar(nrpar)
  integer(c_int), intent(in) :: ipar(nipar)
  integer(c_int), external :: progress    ! asked every check_every steps: non-zero stops
  !f2py integer(c_int) :: steps, stop_now
  !f2py stop_now = progress(steps)
  integer(c_int), intent(out) :: steps_done, nrebuilds, status
  real(c_double), intent(out) :: max_overlap
  real(c_double), intent(out) :: ke(nke)
  integer(c_int), intent(out) :: ke_step(nke)
  !f2py intent(hide), depend(x) :: nd = shape(x, 0)
  !f2py intent(hide), depend(x) :: n = shape(x, 1)
  !f2py intent(hide), depend(w) :: ns = shape(w, 0)
  !f2py intent(hide), depend(w) :: nw = shape(w, 1)
  !f2py intent(hide), depend(rpar) :: nrpar = shape(rpar, 0)
  !f2py intent(hide), depend(ipar) :: nipar = shape(ipar, 0)
  !f2py intent(hide), depend(history_pairs) :: nhcols = shape(history_pairs, 1)
  !f2py intent(hide), depend(history_in) :: nhv = shape(history_in, 0)
  type(settle_params) :: p
  integer :: steps, rebuilds, stat, nsteps, check_every, e, i, j
  integer, allocatable :: samples(:)

  steps_done = 0
  nrebuilds = 0
  max_overlap = 0.0_c_double
  ke = 0.0_c_double
  ke_step = 0
  nh_out = 0
  history_out_pairs = 0
  history_out = 0.0_c_double
  status = status_invalid_input
  if (nrpar /= n_real_params .or. nipar /= n_int_params) return
  if ((nd /= 2 .and. nd /= 3) .or. ns /= nd * 2 - 3 .or. (nw /= 0 .and. nw /= n)) return
  if (n > 0) then
    if (minval(r) <= 0.0_c_double) return
  end if
  p = params_from_arrays(rpar, ipar, nw)
  nsteps = ipar(ip_nsteps)
  check_every = ipar(ip_check_every)
  if (p%dt <= 0.0_c_double .or. p%skin <= 0.0_c_double .or. p%density <= 0.0_c_double) return
  if (p%n_held < 0 .or. p%n_held > n) return
  if (any(p%period(nd:3) /= 0.0_c_double) .or. any(p%period < 0.0_c_double)) return
  if (p%cylinder_radius < 0.0_c_double .or. (p%cylinder .and. &
      (nd /= 3 .or. p%periodic))) return
  if (nh < 0 .or. nh > nhcols) return
  if (p%history) then
    if (nhv /= 2 * nd .or. capacity < 0) return
    do e = 1, nh
      i = history_pairs(1, e)
      j = history_pairs(2, e)
      if (i < 1 .or. i > n .or. j == i .or. j > n .or. j < -(2 * nd - 1) .or. j == 0) return
    end do
    if (p%pair_law%tangential == tangential_mindlin .and. p%friction > 0.0_c_double .or. &
        p%wall_law%tangential == tangential_mindlin .and. p%wall_friction > 0.0_c_double) then
      if (p%pair_law%kt_ratio <= 0.0_c_double .or. p%wall_law%kt_ratio <= 0.0_c_double) return
    end if
    if (p%use_rolling .and. p%pair_law%mu_roll > 0.0_c_double .and. &
        p%pair_law%k_roll <= 0.0_c_double) return
  end if
  status = status_unsupported
  if (p%integrator /= integrator_algorithm2 .and. p%integrator /= integrator_forward_euler) return

  allocate(samples(nke))
  if (nd == 2) then
    call settle_2d(p, n, x, v, w, r, nsteps, check_every, progress, steps, rebuilds, max_overlap, &
                   ke, samples, history_pairs(:, 1:nh), history_in(:, 1:nh), history_out_pairs, &
                   history_out, nh_out, stat)
  else
    call settle_3d(p, n, x, v, w, r, nsteps, check_every, progress, steps, rebuilds, max_overlap, &
                   ke, samples, history_pairs(:, 1:nh), history_in(:, 1:nh), history_out_pairs, &
                   history_out, nh_out, stat)
  end if
  steps_done = steps
  nrebuilds = rebuilds
  ke_step = samples
  status = stat
end subroutine settle

!> The slots of settle's parameter arrays (the rp_* and ip_* constants of pypack_params),
!> in the order box, period, cylinder_radius, density, young, poisson, young_wall,
!> poisson_wall, damping, friction, wall_friction, gravity, drag, vfluid, alpha1, beta1,
!> alpha2, beta2, cutoff, dt, skin, max_overlap, ke_stop, tangential_damping,
!> rolling_stiffness, rolling_damping, rolling_friction (real_slots) and nsteps,
!> check_every, nthreads, integrator, n_held, ke_stop_from, tangential, rolling
!> (int_slots), 1-based; nreal and
!> nint are the arrays' lengths. pypack/native/settle.py holds the same names in the same
!> order; tests/test_core_api.py checks both against the constants.
subroutine settle_slots(real_slots, int_slots, nreal, nint)
  use, intrinsic :: iso_c_binding, only: c_int
  use pypack_params, only: rp_box, rp_period, rp_cylinder_radius, rp_density, rp_young, &
                           rp_poisson, rp_young_wall, rp_poisson_wall, rp_damping, rp_friction, &
                           rp_wall_friction, rp_gravity, rp_drag, rp_vfluid, rp_alpha1, &
                           rp_beta1, rp_alpha2, rp_beta2, rp_cutoff, rp_dt, rp_skin, &
                           rp_max_overlap, rp_ke_stop, rp_tangential_damping, &
                           rp_rolling_stiffness, rp_rolling_damping, rp_rolling_friction, &
                           n_real_params, ip_nsteps, ip_check_every, ip_nthreads, ip_integrator, &
                           ip_n_held, ip_ke_stop_from, ip_tangential, ip_rolling, n_int_params
  implicit none (type, external)
  integer(c_int), intent(out) :: real_slots(27), int_slots(8), nreal, nint
  real_slots = [rp_box, rp_period, rp_cylinder_radius, rp_density, rp_young, rp_poisson, &
                rp_young_wall, rp_poisson_wall, rp_damping, rp_friction, rp_wall_friction, &
                rp_gravity, rp_drag, rp_vfluid, rp_alpha1, rp_beta1, rp_alpha2, rp_beta2, &
                rp_cutoff, rp_dt, rp_skin, rp_max_overlap, rp_ke_stop, rp_tangential_damping, &
                rp_rolling_stiffness, rp_rolling_damping, rp_rolling_friction]
  int_slots = [ip_nsteps, ip_check_every, ip_nthreads, ip_integrator, ip_n_held, ip_ke_stop_from, &
               ip_tangential, ip_rolling]
  nreal = n_real_params
  nint = n_int_params
end subroutine settle_slots

!> All pairs (i, j), i < j (1-based), with |x_j - x_i| < max(r_i + r_j, cutoff) + skin,
!> from the linked-cell grid; along axes with period(k) > 0 positions must lie in
!> [0, period(k)) and distances take the minimum image. If capacity is too small, status
!> is status_capacity and npairs says how many there are. The pairs come sorted by (i, j).
subroutine neighbour_pairs(x, r, nd, n, cutoff, skin, period, capacity, pairs, npairs, status)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use pypack_kinds, only: status_ok, status_invalid_input, status_capacity
  use pypack_cells, only: cell_grid, neighbour_list, grid_build, neighbour_list_build
  implicit none (type, external)
  integer(c_int), intent(in) :: nd, n, capacity
  real(c_double), intent(in) :: x(nd, n), r(n), cutoff, skin, period(3)
  integer(c_int), intent(out) :: pairs(2, capacity), npairs, status
  !f2py intent(hide), depend(x) :: nd = shape(x, 0)
  !f2py intent(hide), depend(x) :: n = shape(x, 1)
  type(cell_grid) :: grid
  type(neighbour_list) :: nl
  integer :: i, k, m, a, j

  pairs = 0
  npairs = 0
  status = status_invalid_input
  if (n == 0) then
    status = status_ok
    return
  end if
  call grid_build(grid, x, max(2.0_c_double * maxval(r), cutoff) + skin, status, period)
  if (status /= status_ok) return
  call neighbour_list_build(nl, grid, x, r, cutoff, skin)
  npairs = nl%npairs
  if (npairs > capacity) then
    status = status_capacity
    return
  end if
  m = 0
  do i = 1, n
    do k = nl%start(i), nl%start(i + 1) - 1
      ! insertion into the row's sorted partners (a row holds a few tens at most)
      j = nl%items(k)
      a = m
      do while (a > nl%start(i) - 1)
        if (pairs(2, a) <= j) exit
        pairs(2, a + 1) = pairs(2, a)
        a = a - 1
      end do
      pairs(2, a + 1) = j
      m = m + 1
      pairs(1, m) = i
    end do
  end do
  status = status_ok
end subroutine neighbour_pairs

!> Random sequential addition of one layer in the slab [z_lo, z_hi] until the particle
!> volume (disc area in 2D) reaches target. law: 0 congruent (radius), 1 truncated
!> Gaussian (mean, std, r_lo, r_hi). keep_radius /= 0: retry a drawn radius until it is
!> placed (exact size law) instead of drawing a new one each try (docs/model.md, section 1).
!> state: the six MRG32k3a words (integers below 2**32, carried as doubles, which hold
!> them exactly), advanced in place. tries: centres drawn.
!> status_rsa_saturated: max_tries consecutive failed tries; status_capacity: more than
!> capacity particles are needed; status_invalid_input: invalid law, sizes or state.
subroutine rsa_layer(x_old, r_old, nd, n_old, box, period, cylinder_radius, z_lo, z_hi, &
                     target, law, radius, mean, std, r_lo, r_hi, keep_radius, state, max_tries, &
                     capacity, x_new, r_new, n_new, tries, status)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use, intrinsic :: iso_fortran_env, only: int64
  use pypack_rsa, only: rsa_fill => rsa_layer
  implicit none (type, external)
  integer(c_int), intent(in) :: nd, n_old, law, keep_radius, max_tries, capacity
  real(c_double), intent(in) :: x_old(nd, n_old), r_old(n_old), box(3), period(3)
  real(c_double), intent(in) :: cylinder_radius, z_lo, z_hi, target
  real(c_double), intent(in) :: radius, mean, std, r_lo, r_hi
  real(c_double), intent(inout) :: state(6)
  real(c_double), intent(out) :: x_new(nd, capacity), r_new(capacity), tries
  !f2py intent(hide), depend(x_old) :: nd = shape(x_old, 0)
  !f2py intent(hide), depend(x_old) :: n_old = shape(x_old, 1)
  integer(c_int), intent(out) :: n_new, status
  integer :: n, stat
  integer(int64) :: words(6), count

  words = nint(state, int64)
  call rsa_fill(x_old, r_old, box(1:nd - 1), period(1:nd - 1), cylinder_radius, z_lo, z_hi, &
                target, law, radius, mean, std, r_lo, r_hi, keep_radius /= 0, words, max_tries, &
                x_new, r_new, n, count, stat)
  state = real(words, c_double)
  tries = real(count, c_double)
  n_new = n
  status = stat
end subroutine rsa_layer

!> Random sequential addition of the given radii, in their order (largest first, say),
!> in the slab [z_lo, z_hi]: placed(k) = 1 when radii(k) found a place (at x_new(:, k))
!> within max_tries tries, 0 when it was left out. Container arguments as rsa_layer.
subroutine rsa_place(x_old, r_old, nd, n_old, box, period, cylinder_radius, z_lo, z_hi, &
                     radii, m, state, max_tries, x_new, placed, n_new, tries, status)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use, intrinsic :: iso_fortran_env, only: int64
  use pypack_rsa, only: rsa_place_layer => rsa_place
  implicit none (type, external)
  integer(c_int), intent(in) :: nd, n_old, m, max_tries
  real(c_double), intent(in) :: x_old(nd, n_old), r_old(n_old), box(3), period(3)
  real(c_double), intent(in) :: cylinder_radius, z_lo, z_hi, radii(m)
  real(c_double), intent(inout) :: state(6)
  real(c_double), intent(out) :: x_new(nd, m), tries
  integer(c_int), intent(out) :: placed(m), n_new, status
  !f2py intent(hide), depend(x_old) :: nd = shape(x_old, 0)
  !f2py intent(hide), depend(x_old) :: n_old = shape(x_old, 1)
  !f2py intent(hide), depend(radii) :: m = shape(radii, 0)
  integer :: n, stat
  integer(int64) :: words(6), count
  logical :: ok(m)

  words = nint(state, int64)
  call rsa_place_layer(x_old, r_old, box(1:nd - 1), period(1:nd - 1), cylinder_radius, z_lo, &
                       z_hi, radii, words, max_tries, x_new, ok, n, count, stat)
  state = real(words, c_double)
  tries = real(count, c_double)
  placed = merge(1, 0, ok)
  n_new = n
  status = stat
end subroutine rsa_place

!> The status codes of the compiled core, in the order ok, nonfinite, overlap,
!> rsa_saturated, invalid_input, unsupported, capacity, interrupted (pypack.native.Status).
subroutine status_codes(codes)
  use, intrinsic :: iso_c_binding, only: c_int
  use pypack_kinds, only: status_ok, status_nonfinite, status_overlap, status_rsa_saturated, &
                          status_invalid_input, status_unsupported, status_capacity, &
                          status_interrupted
  implicit none (type, external)
  integer(c_int), intent(out) :: codes(8)
  codes = [status_ok, status_nonfinite, status_overlap, status_rsa_saturated, &
           status_invalid_input, status_unsupported, status_capacity, status_interrupted]
end subroutine status_codes
