! Body of the modules pypack_integrate_2d and pypack_integrate_3d (included by both).
! The including module defines the parameters nd (space dimension: 2 or 3) and
! ns (spin components: 1 in 2D, 3 in 3D), so that each dimension is compiled for its
! own number of components and no 2D scene carries a third one (DESIGN section 2).

  !> Settle one stage: run up to nsteps explicit steps (SPEC section 3) inside Fortran.
  !> w is (ns, n) when p%rotations, (ns, 0) otherwise: no spin work, no moments.
  !> ke(k) is the kinetic energy (J) after step ke_step(k); unused samples keep step 0.
  subroutine settle(p, n, x, v, w, r, nsteps, steps_done, nrebuilds, max_overlap, &
                    ke, ke_step, status)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nsteps
    real(dp), intent(inout) :: x(nd, n), v(nd, n), w(:, :)
    real(dp), intent(in) :: r(n)
    integer, intent(out) :: steps_done, nrebuilds, status
    real(dp), intent(out) :: max_overlap
    real(dp), intent(out) :: ke(:)
    integer, intent(out) :: ke_step(:)

    real(dp), allocatable :: f(:, :), tq(:, :), mass(:), inv_m(:), inv_j(:), xref(:, :)
    type(cell_grid) :: grid
    type(neighbour_list) :: nl
    real(dp) :: reach, half_skin2, step_overlap, drift, energy
    integer :: step, nke, next_sample, isample
    integer, parameter :: ke_stop_every = 100

    status = status_ok
    steps_done = 0
    nrebuilds = 0
    max_overlap = 0.0_dp
    ke = 0.0_dp
    ke_step = 0
    if (n == 0 .or. nsteps <= 0) return

    allocate(mass(n), inv_m(n), xref(nd, n), f(nd, n))
    mass = p%density * (4.0_dp / 3.0_dp) * pi * r**3
    inv_m = 1.0_dp / mass
    if (p%rotations) then
      allocate(tq(ns, n), inv_j(n))
      inv_j = 1.0_dp / (0.4_dp * mass * r**2)     ! sphere: j = (2/5) m r^2 (SPEC 2)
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
      call compute_forces(p, n, x, v, w, r, mass, nl, f, tq, step_overlap)
      max_overlap = max(max_overlap, step_overlap)
      if (step_overlap > p%max_overlap) then
        status = status_overlap
        exit
      end if
      call advance(p, n, x, v, w, f, tq, inv_m, inv_j, xref, drift)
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
      if (p%ke_stop > 0.0_dp .and. mod(step, ke_stop_every) == 0) then
        energy = kinetic_energy(n, v, w, mass, r)
        if (energy < p%ke_stop * n) exit
      end if
    end do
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
      call grid_build(grid, x, reach, stat)
      if (stat /= status_ok) return
      call neighbour_list_build(nl, grid, x, r, p%cutoff, p%skin)
      xref = x
      nrebuilds = nrebuilds + 1
    end subroutine rebuild
  end subroutine settle

  !> Total force and moment on every particle: gravity, drag, pair contacts from the
  !> half list (Newton's third law), near-field pairs, walls. step_overlap returns the
  !> largest delta / min(r_i, r_j) of this step.
  subroutine compute_forces(p, n, x, v, w, r, mass, nl, f, tq, step_overlap)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(:, :), r(n), mass(n)
    type(neighbour_list), intent(in) :: nl
    real(dp), intent(inout) :: f(:, :), tq(:, :)
    real(dp), intent(out) :: step_overlap
    integer :: i, j, k, axis
    real(dp) :: dx(nd), nvec(nd), d2, d, rs, delta, rstar, mstar, fvec(nd), mvec(ns), &
                wi(ns), wj(ns), zero_spin(ns), rc2, fnear, gap, side
    real(dp) :: wall_normal(nd)

    zero_spin = 0.0_dp
    rc2 = p%cutoff**2
    do i = 1, n
      f(:, i) = 0.0_dp
      f(nd, i) = -mass(i) * p%gravity                          ! jamming force, -z / -y
      if (p%use_drag) f(:, i) = f(:, i) - p%drag * (v(:, i) - p%vfluid(1:nd))
    end do
    if (p%rotations) tq = 0.0_dp
    step_overlap = 0.0_dp
    wi = 0.0_dp
    wj = 0.0_dp

    !$omp parallel do if(p%nthreads > 1) num_threads(p%nthreads) schedule(dynamic, 256) &
    !$omp   default(shared) private(i, j, k, dx, nvec, d2, d, rs, delta, rstar, mstar, &
    !$omp   fvec, mvec, wi, wj, fnear) reduction(+:f, tq) reduction(max:step_overlap)
    do i = 1, n
      do k = nl%start(i), nl%start(i + 1) - 1
        j = nl%items(k)
        dx = x(:, j) - x(:, i)
        d2 = sum(dx * dx)
        rs = r(i) + r(j)
        if (d2 < rs * rs) then
          d = sqrt(d2)
          nvec = dx / d
          delta = rs - d                                        ! SPEC 2: delta > 0
          step_overlap = max(step_overlap, delta / min(r(i), r(j)))
          rstar = r(i) * r(j) / rs
          mstar = mass(i) * mass(j) / (mass(i) + mass(j))
          if (p%rotations) then
            wi = w(:, i)
            wj = w(:, j)
          end if
          call contact_law(p, nvec, delta, rstar, mstar, p%estar, v(:, j) - v(:, i), &
                           r(i), r(j), wi, wj, fvec, mvec)
          f(:, i) = f(:, i) + fvec
          f(:, j) = f(:, j) - fvec
          if (p%rotations) then                                 ! m = r^C x F_t (SPEC 2)
            tq(:, i) = tq(:, i) + r(i) * mvec
            tq(:, j) = tq(:, j) + r(j) * mvec
          end if
        end if
        if (p%use_nearfield) then
          if (d2 < rc2) then
            d = sqrt(d2)
            fnear = nearfield_force(d, p%alpha1, p%beta1, p%alpha2, p%beta2)
            f(:, i) = f(:, i) + (fnear / d) * dx
            f(:, j) = f(:, j) - (fnear / d) * dx
          end if
        end if
      end do
    end do
    !$omp end parallel do

    ! Rigid walls: x_k = 0 and x_k = box(k) on the lateral axes, the floor x_nd = 0, no
    ! lid. Same law with r* = r_i, m* = m_i, and the wall's E*, nu (SPEC 2).
    do i = 1, n
      do axis = 1, nd
        do k = 1, 2
          if (k == 1) then
            gap = x(axis, i)
            side = -1.0_dp
          else
            if (axis == nd) exit
            gap = p%box(axis) - x(axis, i)
            side = 1.0_dp
          end if
          delta = r(i) - gap
          if (delta <= 0.0_dp) cycle
          step_overlap = max(step_overlap, delta / r(i))
          wall_normal = 0.0_dp
          wall_normal(axis) = side                              ! from the particle to the wall
          if (p%rotations) wi = w(:, i)
          call contact_law(p, wall_normal, delta, r(i), mass(i), p%estar_wall, -v(:, i), &
                           r(i), 0.0_dp, wi, zero_spin, fvec, mvec)
          f(:, i) = f(:, i) + fvec
          if (p%rotations) tq(:, i) = tq(:, i) + r(i) * mvec
        end do
      end do
    end do
  end subroutine compute_forces

  !> Force on i of one contact (SPEC 2) and mvec = n x F_t, whose moments are
  !> r_i mvec on i and r_j mvec on j. dv = v_j - v_i; for a wall, r_j = 0 and w_j = 0.
  pure subroutine contact_law(p, nvec, delta, rstar, mstar, estar, dv, ri, rj, wi, wj, &
                              fvec, mvec)
    type(settle_params), intent(in) :: p
    real(dp), intent(in) :: nvec(nd), delta, rstar, mstar, estar, dv(nd), ri, rj, wi(ns), wj(ns)
    real(dp), intent(out) :: fvec(nd), mvec(ns)
    real(dp) :: fn, u(nd), slip, speed
    real(dp), parameter :: tiny_slip = 1.0e-12_dp              ! m/s: no direction below this

    fn = normal_force(delta, -dot_product(dv, nvec), estar, rstar, mstar, p%damping)
    fvec = -fn * nvec
    mvec = 0.0_dp
    if (.not. p%use_friction .or. fn <= 0.0_dp) return
    ! Sliding velocity of the contact points, r_i^C = r_i n, r_j^C = -r_j n (SPEC 2).
    u = dv
    if (p%rotations) u = u - spin_cross(wj, rj * nvec) - spin_cross(wi, ri * nvec)
    u = u - dot_product(u, nvec) * nvec
    speed = sqrt(dot_product(u, u))
    if (speed <= tiny_slip) return
    slip = p%friction * fn / speed
    fvec = fvec + slip * u                                      ! F_t = mu_d F_n tau
    if (p%rotations) mvec = wedge(nvec, slip * u)
  end subroutine contact_law

  !> omega x a: in 2D omega is the single component normal to the plane.
  pure function spin_cross(omega, a) result(c)
    real(dp), intent(in) :: omega(ns), a(nd)
    real(dp) :: c(nd)
    if (nd == 2) then
      c(1) = -omega(1) * a(2)
      c(2) = omega(1) * a(1)
    else
      c(1) = omega(2) * a(3) - omega(3) * a(2)
      c(2) = omega(3) * a(1) - omega(1) * a(3)
      c(3) = omega(1) * a(2) - omega(2) * a(1)
    end if
  end function spin_cross

  !> a x b as a spin-space vector: the out-of-plane component in 2D.
  pure function wedge(a, b) result(c)
    real(dp), intent(in) :: a(nd), b(nd)
    real(dp) :: c(ns)
    if (nd == 2) then
      c(1) = a(1) * b(2) - a(2) * b(1)
    else
      c(1) = a(2) * b(3) - a(3) * b(2)
      c(2) = a(3) * b(1) - a(1) * b(3)
      c(3) = a(1) * b(2) - a(2) * b(1)
    end if
  end function wedge

  !> One theta = 0 step (SPEC 3). Algorithm 2 advances x with v(t+dt); forward Euler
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
    if (p%integrator == integrator_algorithm2) then
      do i = 1, n
        v(:, i) = v(:, i) + (dt * inv_m(i)) * f(:, i)
        x(:, i) = x(:, i) + dt * v(:, i)
        d2 = sum((x(:, i) - xref(:, i))**2)
        drift = max(drift, d2)
        total = total + d2
      end do
    else
      do i = 1, n
        x(:, i) = x(:, i) + dt * v(:, i)
        v(:, i) = v(:, i) + (dt * inv_m(i)) * f(:, i)
        d2 = sum((x(:, i) - xref(:, i))**2)
        drift = max(drift, d2)
        total = total + d2
      end do
    end if
    if (p%rotations) then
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
