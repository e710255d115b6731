! Body of the modules pypack_integrate_2d and pypack_integrate_3d (included by both).
! The including module defines the parameters nd (space dimension: 2 or 3) and
! ns (spin components: 1 in 2D, 3 in 3D), so that each dimension is compiled for its
! own number of components and no 2D scene carries a third one (docs/model.md, section 3).

  !> Settle one stage: run up to nsteps explicit steps (paper's Algorithm 2, docs/model.md, section 3) inside
  !> Fortran.
  !> w is (ns, n) when p%rotations, (ns, 0) otherwise: no spin work, no moments.
  !> ke(k) is the kinetic energy (J) after step ke_step(k); unused samples keep step 0.
  !> The last p%n_held particles are held fixed (active zone, docs/model.md, section 3):
  !> they act as contact partners of the moving ones with their given position and
  !> velocity (the caller passes them at rest), and cost no integration, no gravity, no
  !> walls and no pairs among themselves.
  subroutine settle(p, n, x, v, w, r, nsteps, check_every, progress, steps_done, nrebuilds, &
                    max_overlap, ke, ke_step, status)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nsteps, check_every
    procedure(progress_callback) :: progress
    real(dp), intent(inout) :: x(nd, n), v(nd, n), w(:, :)
    real(dp), intent(in) :: r(n)
    integer, intent(out) :: steps_done, nrebuilds, status
    real(dp), intent(out) :: max_overlap
    real(dp), intent(out) :: ke(:)
    integer, intent(out) :: ke_step(:)

    real(dp), allocatable :: f(:, :), tq(:, :), mass(:), inv_m(:), inv_j(:), inv_r(:), xref(:, :)
    type(pair_table) :: pairs                       ! per listed pair: coefficients, state
    integer, allocatable :: walls(:)                ! moving particles that can reach a wall
    type(cell_grid) :: grid
    type(neighbour_list) :: nl
    type(thread_forces) :: work
    real(dp) :: reach, half_skin2, step_overlap, drift, energy
    integer :: step, nke, next_sample, isample, nm
    integer, parameter :: ke_stop_every = 100

    status = status_ok
    steps_done = 0
    nrebuilds = 0
    max_overlap = 0.0_dp
    ke = 0.0_dp
    ke_step = 0
    if (n == 0 .or. nsteps <= 0) return
    nm = n - min(n, max(0, p%n_held))          ! moving particles: 1..nm
    if (nm == 0) return

    allocate(mass(n), inv_m(n), inv_r(n), xref(nd, n), f(nd, n))
    mass = p%density * (4.0_dp / 3.0_dp) * pi * r**3
    inv_m = 1.0_dp / mass
    inv_r = 1.0_dp / r
    if (p%rotations) then
      allocate(tq(ns, n), inv_j(n))
      inv_j = 1.0_dp / (0.4_dp * mass * r**2)     ! sphere: j = (2/5) m r^2 (docs/model.md, section 2)
    else
      allocate(tq(ns, 0), inv_j(0))
    end if

    reach = max(2.0_dp * maxval(r), p%cutoff) + p%skin
    half_skin2 = (0.5_dp * p%skin)**2
    call rebuild(status)
    if (status /= status_ok) return

    nke = size(ke)
    isample = 1
    next_sample = sample_step(1)
    do step = 1, nsteps
      call compute_forces(p, n, nm, x, v, w, r, mass, inv_r, nl, pairs, walls, f, tq, &
                          step_overlap, work)
      max_overlap = max(max_overlap, step_overlap)
      if (step_overlap > p%max_overlap) then
        status = status_overlap
        exit
      end if
      call advance(p, nm, x, v, w, f, tq, inv_m, inv_j, xref, drift)
      steps_done = step
      if (.not. ieee_is_finite(drift)) then
        status = status_nonfinite
        exit
      end if
      if (drift > half_skin2) then
        call rebuild(status)
        if (status /= status_ok) exit
      end if
      if (step == next_sample) then
        ke(isample) = kinetic_energy(n, v, w, mass, r)
        ke_step(isample) = step
        isample = isample + 1
        next_sample = sample_step(isample)
      end if
      if (p%ke_stop > 0.0_dp .and. step >= p%ke_stop_from .and. mod(step, ke_stop_every) == 0) then
        energy = kinetic_energy(n, v, w, mass, r)
        ! Settled: slow, and no moving particle in flight (under gravity a particle at
        ! rest touches something; a low energy alone can be a bounce at its apex).
        if (energy < p%ke_stop * nm) then
          if (all_touching(p, n, nm, x, r, nl)) exit
        end if
      end if
      if (check_every > 0) then
        if (mod(step, check_every) == 0) then
          if (progress(int(step, c_int)) /= 0) then
            status = status_interrupted
            exit
          end if
        end if
      end if
    end do
    if (p%periodic) call wrap_positions(p, n, x)
    ! Always report the final state's energy in the last filled sample slot.
    if (nke > 0 .and. status == status_ok) then
      if (isample <= nke) then
        ke(isample) = kinetic_energy(n, v, w, mass, r)
        ke_step(isample) = steps_done
      end if
    end if

  contains

    !> Steps after which the k-th of nke kinetic-energy samples is taken.
    pure integer function sample_step(k)
      integer, intent(in) :: k
      if (k > nke .or. nke == 0) then
        sample_step = -1
      else
        sample_step = int((int(k, 8) * nsteps) / nke)
      end if
    end function sample_step

    subroutine rebuild(stat)
      integer, intent(out) :: stat
      ! Periodic axes: positions are wrapped into [0, period) here and at the end only;
      ! between list builds they move freely, and distances take the minimum image.
      if (p%periodic) call wrap_positions(p, n, x)
      call grid_build(grid, x, reach, stat, p%period)
      if (stat /= status_ok) return
      call neighbour_list_build(nl, grid, x, r, p%cutoff, p%skin, rows=nm)
      call pair_coefficients(p, n, r, mass, nl, pairs)
      call near_walls(p, n, nm, x, r, walls)
      xref = x
      nrebuilds = nrebuilds + 1
    end subroutine rebuild
  end subroutine settle

  !> Total force and moment on every particle: gravity, drag, pair contacts from the
  !> half list (Newton's third law), near-field pairs, walls. step_overlap returns the
  !> largest delta / min(r_i, r_j) of this step. pairs holds the listed pairs' law
  !> coefficients (pair_coefficients) and contact states, each updated by its row only.
  !> work holds the per-thread buffers of the parallel loop (allocated here on first use;
  !> untouched with one thread). Only the moving particles 1..nm get forces; entries
  !> nm+1..n of f and tq are scratch.
  subroutine compute_forces(p, n, nm, x, v, w, r, mass, inv_r, nl, pairs, walls, f, tq, &
                            step_overlap, work)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nm
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(:, :), r(n), mass(n), inv_r(n)
    type(neighbour_list), intent(in) :: nl
    type(pair_table), intent(inout) :: pairs
    integer, intent(in) :: walls(:)
    real(dp), intent(inout) :: f(:, :), tq(:, :)
    real(dp), intent(out) :: step_overlap
    type(thread_forces), intent(inout) :: work
    integer :: i, j, t, team, lo, hi

    if (p%use_drag) then
      do i = 1, nm
        f(:, i) = -p%drag * (v(:, i) - p%vfluid(1:nd))          ! drag -c (v - v_fluid)
      end do
    else
      f(:, 1:nm) = 0.0_dp
    end if
    f(nd, 1:nm) = f(nd, 1:nm) - mass(1:nm) * p%gravity          ! jamming force, -z / -y
    if (p%rotations) tq(:, 1:nm) = 0.0_dp
    step_overlap = 0.0_dp

    ! Pair rows in parallel only with several threads; one thread runs the plain loop
    ! into f and tq. With several, thread t takes a contiguous block of rows and sums
    ! into its own buffers, which are then added to f and tq in thread order 1, 2, ...:
    ! forces agree with the serial ones to round-off, and a seed gives the same pack for
    ! the same thread count, run after run.
    if (p%nthreads > 1) then
      if (.not. allocated(work%f)) then
        allocate(work%f(nd, n, p%nthreads), work%tq(ns, size(tq, 2), p%nthreads), &
                 work%overlap(p%nthreads))
      end if
      ! Every slot is cleared here, not by its thread: a slot whose thread the runtime
      ! does not start in this step (a smaller team) must add nothing.
      work%f = 0.0_dp
      if (p%rotations) work%tq = 0.0_dp
      work%overlap = 0.0_dp
      !$omp parallel num_threads(p%nthreads) default(shared) private(i, t, team, lo, hi)
      t = 1
      team = 1
      !$ t = omp_get_thread_num() + 1
      !$ team = omp_get_num_threads()
      lo = int((int(t - 1, int64) * nm) / team) + 1
      hi = int((int(t, int64) * nm) / team)
      do i = lo, hi
        call pair_row(p, i, n, x, v, w, r, inv_r, nl%start, nl%items, pairs%k, pairs%d, &
                      pairs%state, work%f(:, :, t), work%tq(:, :, t), work%overlap(t))
      end do
      !$omp end parallel
      ! The combine is split by particle, each summing its threads' parts in thread order.
      !$omp parallel do num_threads(p%nthreads) private(t)
      do j = 1, nm
        do t = 1, size(work%f, 3)
          f(:, j) = f(:, j) + work%f(:, j, t)
        end do
      end do
      if (p%rotations) then
        !$omp parallel do num_threads(p%nthreads) private(t)
        do j = 1, nm
          do t = 1, size(work%tq, 3)
            tq(:, j) = tq(:, j) + work%tq(:, j, t)
          end do
        end do
      end if
      step_overlap = maxval(work%overlap)
    else
      do i = 1, nm
        call pair_row(p, i, n, x, v, w, r, inv_r, nl%start, nl%items, pairs%k, pairs%d, &
                      pairs%state, f, tq, step_overlap)
      end do
    end if

    call wall_contacts(p, n, walls, x, v, w, r, mass, inv_r, f, tq, step_overlap)
  end subroutine compute_forces

  !> Whether every moving particle 1..nm touches a particle (moving or held) or a wall.
  function all_touching(p, n, nm, x, r, nl) result(all_touch)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nm
    real(dp), intent(in) :: x(nd, n), r(n)
    type(neighbour_list), intent(in) :: nl
    logical :: all_touch
    logical, allocatable :: touch(:)
    integer :: i, j, k, axis
    real(dp) :: dx(nd), inv_period(nd)

    allocate(touch(n))
    touch = .false.
    inv_period = 0.0_dp
    where (p%period(1:nd) > 0.0_dp) inv_period = 1.0_dp / p%period(1:nd)
    do i = 1, nm
      if (x(nd, i) < r(i)) touch(i) = .true.
      if (p%cylinder) then
        if (sqrt(sum(x(1:nd - 1, i)**2)) > p%cylinder_radius - r(i)) touch(i) = .true.
      else
        do axis = 1, nd - 1
          if (p%period(axis) > 0.0_dp) cycle
          if (x(axis, i) < r(i) .or. x(axis, i) > p%box(axis) - r(i)) touch(i) = .true.
        end do
      end if
      do k = nl%start(i), nl%start(i + 1) - 1
        j = nl%items(k)
        dx = x(:, j) - x(:, i)
        if (p%periodic) dx = dx - p%period(1:nd) * anint(dx * inv_period)
        if (sum(dx * dx) < (r(i) + r(j))**2) then
          touch(i) = .true.
          touch(j) = .true.
        end if
      end do
    end do
    all_touch = all(touch(1:nm))
  end function all_touching

  !> The moving particles 1..nm within r + skin of the floor or a lateral wall, in index
  !> order: between list builds no particle moves more than skin / 2 (the rebuild rule),
  !> so no other can touch a wall before the next build. Walls cost O(those), not O(n).
  subroutine near_walls(p, n, nm, x, r, walls)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nm
    real(dp), intent(in) :: x(nd, n), r(n)
    integer, allocatable, intent(inout) :: walls(:)
    integer, allocatable :: found(:)
    integer :: i, axis, count
    real(dp) :: reach
    logical :: near

    allocate(found(nm))
    count = 0
    do i = 1, nm
      reach = r(i) + p%skin
      near = x(nd, i) < reach
      if (p%cylinder) then
        near = near .or. sqrt(sum(x(1:nd - 1, i)**2)) > p%cylinder_radius - reach
      else
        do axis = 1, nd - 1
          if (p%period(axis) > 0.0_dp) cycle
          near = near .or. x(axis, i) < reach .or. x(axis, i) > p%box(axis) - reach
        end do
      end if
      if (near) then
        count = count + 1
        found(count) = i
      end if
    end do
    if (allocated(walls)) deallocate(walls)
    allocate(walls(count))
    walls = found(1:count)
  end subroutine near_walls

  !> Wrap the periodic coordinates into [0, period).
  subroutine wrap_positions(p, n, x)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n
    real(dp), intent(inout) :: x(nd, n)
    integer :: axis
    do axis = 1, nd - 1
      if (p%period(axis) > 0.0_dp) x(axis, :) = modulo(x(axis, :), p%period(axis))
    end do
  end subroutine wrap_positions

  !> Rigid walls: the floor x_nd = 0, no lid, and either the planes x_k = 0 and
  !> x_k = box(k) on each lateral axis that is not periodic, or (cylinder) the curved
  !> wall at distance R from the vertical axis through x = y = 0. The pair's law
  !> (contact_law) with r* = r_i, m* = m_i, the wall's E* and mu_d, and the wall at rest
  !> with no spin (docs/model.md, section 2).
  subroutine wall_contacts(p, n, walls, x, v, w, r, mass, inv_r, f, tq, step_overlap)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, walls(:)
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(:, :), r(n), mass(n), inv_r(n)
    real(dp), intent(inout) :: f(:, :), tq(:, :), step_overlap
    integer :: i, k, axis
    real(dp) :: normal(nd), rho
    do k = 1, size(walls)             ! the moving particles near a wall, in index order
      i = walls(k)
      if (x(nd, i) < r(i)) call wall_contact(i, unit_normal(nd, -1.0_dp), r(i) - x(nd, i))
      if (p%cylinder) then
        rho = sqrt(sum(x(1:nd - 1, i)**2))
        if (rho > p%cylinder_radius - r(i) .and. rho > 0.0_dp) then
          normal = 0.0_dp
          normal(1:nd - 1) = x(1:nd - 1, i) / rho              ! outward, towards the wall
          call wall_contact(i, normal, rho + r(i) - p%cylinder_radius)
        end if
        cycle
      end if
      do axis = 1, nd - 1
        if (p%period(axis) > 0.0_dp) cycle
        if (x(axis, i) < r(i)) call wall_contact(i, unit_normal(axis, -1.0_dp), r(i) - x(axis, i))
        if (x(axis, i) > p%box(axis) - r(i)) &
          call wall_contact(i, unit_normal(axis, 1.0_dp), x(axis, i) + r(i) - p%box(axis))
      end do
    end do

  contains

    pure function unit_normal(axis, side) result(u)
      integer, intent(in) :: axis
      real(dp), intent(in) :: side
      real(dp) :: u(nd)
      u = 0.0_dp
      u(axis) = side
    end function unit_normal

    !> Contact of particle i with a wall whose unit normal points from the particle to
    !> the wall, overlapping it by delta.
    subroutine wall_contact(i, wall_normal, delta)
      integer, intent(in) :: i
      real(dp), intent(in) :: wall_normal(nd), delta
      real(dp) :: fvec(nd), mvec(ns), dv(nd), u(nd), rate
      type(contact_state) :: state      ! no slot per wall contact yet (see contact_state)
      step_overlap = max(step_overlap, delta * inv_r(i))
      dv = -v(:, i)                                             ! wall velocity minus v_i
      rate = -dot_product(dv, wall_normal)                      ! d(delta)/dt
      u = 0.0_dp
      if (p%wall_friction > 0.0_dp) then
        ! Sliding velocity of i's contact point r_i n against the wall (eq. 14 corrected,
        ! docs/model.md, section 6), its normal part removed after the spin term.
        u = dv
        if (p%rotations) u = u - spin_cross(w(:, i), r(i) * wall_normal)
        u = u - dot_product(u, wall_normal) * wall_normal
      end if
      call contact_law(nd, wall_normal, delta, rate, hertz_stiffness(p%estar_wall, r(i)), &
                       damping_coefficient(p%estar_wall, r(i), mass(i), p%damping), &
                       p%wall_friction, u, p%rotations, state, fvec, mvec)
      f(:, i) = f(:, i) + fvec
      if (p%rotations) tq(:, i) = tq(:, i) + r(i) * mvec
    end subroutine wall_contact
  end subroutine wall_contacts

  !> Law coefficients of every listed pair, computed once per list build: Hertz stiffness
  !> k = (4/3) E* sqrt(r*) (paper eq. 7, corrected: docs/model.md, section 6) and
  !> Wellmann-Wriggers damping d = 2 xi sqrt(2 sqrt(r*) E* m*) (eq. 10), with r* and m* of
  !> eqs. 8 and 11. The contact states are made fresh (they hold nothing yet).
  subroutine pair_coefficients(p, n, r, mass, nl, pairs)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n
    real(dp), intent(in) :: r(n), mass(n)
    type(neighbour_list), intent(in) :: nl
    type(pair_table), intent(inout) :: pairs
    integer :: i, j, k
    real(dp) :: rstar, mstar
    if (allocated(pairs%k)) then
      if (size(pairs%k) < nl%npairs) deallocate(pairs%k, pairs%d, pairs%state)
    end if
    if (.not. allocated(pairs%k)) then
      allocate(pairs%k(max(1, nl%npairs)), pairs%d(max(1, nl%npairs)), &
               pairs%state(max(1, nl%npairs)))
    end if
    do i = 1, n
      do k = nl%start(i), nl%start(i + 1) - 1
        j = nl%items(k)
        rstar = r(i) * r(j) / (r(i) + r(j))
        mstar = mass(i) * mass(j) / (mass(i) + mass(j))
        pairs%k(k) = hertz_stiffness(p%estar, rstar)
        pairs%d(k) = damping_coefficient(p%estar, rstar, mstar, p%damping)
        pairs%state(k) = contact_state()
      end do
    end do
  end subroutine pair_coefficients

  !> Forces of the pairs (i, j > i) in particle i's neighbour row: the contact law
  !> (contact_law: Hertz with damping, coefficients from pair_coefficients, sliding
  !> friction and its moments) on each touching pair with its state slot, and the
  !> near-field force within its cut-off. The Fortran unit tests check both against
  !> hand-computed forces.
  !> Two passes over the row, in chunks: a branch-free pass gathers the listed pairs that
  !> touch, then the contact law runs on those only (half of a row's pairs are within
  !> the skin but not touching); the near-field pass runs only when the scene has one.
  !> Explicit-shape dummies (w and tq assumed-size: untouched with rotations off) let
  !> the compiler address them with unit stride.
  subroutine pair_row(p, i, n, x, v, w, r, inv_r, start, items, pair_k, pair_d, state, f, &
                      tq, step_overlap)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: i, n
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(ns, *), r(n), inv_r(n)
    integer, intent(in) :: start(n + 1), items(*)
    real(dp), intent(in) :: pair_k(*), pair_d(*)
    type(contact_state), intent(inout) :: state(*)
    real(dp), intent(inout) :: f(nd, n), tq(ns, *), step_overlap
    integer, parameter :: chunk = 64
    integer :: j, k, c, nc, k0, kend, ck(chunk)
    real(dp) :: cd2(chunk)
    real(dp) :: xi(nd), vi(nd), wi(ns), dx(nd), nvec(nd), dv(nd), u(nd), fi(nd), fvec(nd), &
                mvec(ns), ti(ns), d2, d, rs, ri, rj, delta, rate, fnear, rc2, overlap, &
                inv_period(nd)

    ! Minimum image without a division per pair: anint(dx / L) is 0 on open axes.
    inv_period = 0.0_dp
    if (p%periodic) then
      where (p%period(1:nd) > 0.0_dp) inv_period = 1.0_dp / p%period(1:nd)
    end if
    ri = r(i)
    xi = x(:, i)
    vi = v(:, i)
    fi = 0.0_dp
    ti = 0.0_dp
    wi = 0.0_dp
    if (p%rotations) wi = ri * w(:, i)
    rc2 = p%cutoff**2
    overlap = step_overlap
    kend = start(i + 1) - 1
    do k0 = start(i), kend, chunk
      nc = 0
      do k = k0, min(kend, k0 + chunk - 1)
        j = items(k)
        dx = x(:, j) - xi
        if (p%periodic) dx = dx - p%period(1:nd) * anint(dx * inv_period)
        d2 = sum(dx * dx)
        rs = ri + r(j)
        ck(nc + 1) = k
        cd2(nc + 1) = d2
        nc = nc + merge(1, 0, d2 < rs * rs)
      end do
      do c = 1, nc
        k = ck(c)
        j = items(k)
        dx = x(:, j) - xi
        if (p%periodic) dx = dx - p%period(1:nd) * anint(dx * inv_period)
        d2 = cd2(c)
        rj = r(j)
        rs = ri + rj
        d = sqrt(d2)
        nvec = dx * (1.0_dp / d)
        delta = rs - d                                          ! delta > 0 in contact (eq. 9, sign corrected)
        overlap = max(overlap, delta * max(inv_r(i), inv_r(j)))
        dv = v(:, j) - vi
        rate = -sum(dv * nvec)                                  ! d(delta)/dt
        u = 0.0_dp
        if (p%use_friction) then
          ! Tangential contact-point sliding velocity (eq. 14 corrected, docs/model.md, section 6):
          ! (v_j - r_j w_j x n) - (v_i + r_i w_i x n), minus its normal part -rate n;
          ! the spin terms are normal to n already.
          u = dv + rate * nvec
          if (p%rotations) u = u - spin_cross(rj * w(:, j) + wi, nvec)
        end if
        call contact_law(nd, nvec, delta, rate, pair_k(k), pair_d(k), p%friction, u, &
                         p%rotations, state(k), fvec, mvec)
        if (p%rotations .and. p%use_friction) then              ! m = r^C x F_t on i and j
          ti = ti + ri * mvec
          tq(:, j) = tq(:, j) + rj * mvec
        end if
        fi = fi + fvec
        f(:, j) = f(:, j) - fvec
      end do
    end do
    if (p%use_nearfield) then
      do k = start(i), kend
        j = items(k)
        dx = x(:, j) - xi
        if (p%periodic) dx = dx - p%period(1:nd) * anint(dx * inv_period)
        d2 = sum(dx * dx)
        if (d2 < rc2) then
          d = sqrt(d2)
          fnear = nearfield_force(d, p%alpha1, p%beta1, p%alpha2, p%beta2) / d
          fi = fi + fnear * dx
          f(:, j) = f(:, j) - fnear * dx
        end if
      end do
    end if
    step_overlap = overlap
    f(:, i) = f(:, i) + fi
    if (p%rotations) tq(:, i) = tq(:, i) + ti
  end subroutine pair_row

  !> One theta = 0 step (docs/model.md, section 3) of the particles 1..n (the moving
  !> ones). Algorithm 2 advances x with v(t+dt); forward Euler
  !> with v(t). drift is the largest squared displacement since the last list build,
  !> or NaN/Inf if the state is no longer finite.
  subroutine advance(p, n, x, v, w, f, tq, inv_m, inv_j, xref, drift)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n
    real(dp), intent(inout) :: x(nd, n), v(nd, n), w(:, :)
    real(dp), intent(in) :: f(nd, n), tq(:, :), inv_m(n), inv_j(:), xref(nd, n)
    real(dp), intent(out) :: drift
    integer :: i
    real(dp) :: dt, d2, total

    dt = p%dt
    drift = 0.0_dp
    total = 0.0_dp
    ! With several threads the particles are split among them: each particle's update is
    ! the same arithmetic as in the serial loop, so the state is bit-identical; the max
    ! is exact in any order, and the sum only tests for NaN.
    if (p%integrator == integrator_algorithm2) then
      !$omp parallel do if(p%nthreads > 1) num_threads(p%nthreads) private(d2) &
      !$omp reduction(max: drift) reduction(+: total)
      do i = 1, n
        v(:, i) = v(:, i) + (dt * inv_m(i)) * f(:, i)
        x(:, i) = x(:, i) + dt * v(:, i)
        d2 = sum((x(:, i) - xref(:, i))**2)
        drift = max(drift, d2)
        total = total + d2
      end do
    else
      !$omp parallel do if(p%nthreads > 1) num_threads(p%nthreads) private(d2) &
      !$omp reduction(max: drift) reduction(+: total)
      do i = 1, n
        x(:, i) = x(:, i) + dt * v(:, i)
        v(:, i) = v(:, i) + (dt * inv_m(i)) * f(:, i)
        d2 = sum((x(:, i) - xref(:, i))**2)
        drift = max(drift, d2)
        total = total + d2
      end do
    end if
    if (p%rotations) then
      !$omp parallel do if(p%nthreads > 1) num_threads(p%nthreads)
      do i = 1, n
        w(:, i) = w(:, i) + (dt * inv_j(i)) * tq(:, i)
      end do
    end if
    ! NaN does not survive max() reliably but always propagates through a sum.
    if (.not. ieee_is_finite(total)) drift = total
  end subroutine advance

  !> Translational plus rotational kinetic energy, J (j = (2/5) m r^2).
  pure function kinetic_energy(n, v, w, mass, r) result(energy)
    integer, intent(in) :: n
    real(dp), intent(in) :: v(nd, n), w(:, :), mass(n), r(n)
    real(dp) :: energy
    energy = 0.5_dp * sum(mass * sum(v**2, dim=1))
    if (size(w, 2) == n) energy = energy + 0.2_dp * sum(mass * r**2 * sum(w**2, dim=1))
  end function kinetic_energy
