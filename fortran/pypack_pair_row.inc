! Body of pair_row and history_row (pypack_integrate.inc), which include it after
! declaring the constant with_history: the paper's law, written out so that it is inlined,
! or the scene's history law. Two procedures from one text, so that neither carries the
! other's work (docs/performance.md, "Contact laws with history", measures both).
    type(settle_params), intent(in) :: p
    integer, intent(in) :: i, n, nm, last
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(ns, *), r(n), inv_r(n)
    integer, intent(in) :: start(n + 1), items(*)
    logical, intent(in) :: alike                  ! one radius: k_alike, d_alike for all pairs
    real(dp), intent(in) :: k_alike, d_alike, pair_k(*), pair_d(*)
    real(dp), intent(inout) :: slip(nd, *), roll(nd, *)
    real(dp), intent(inout) :: f(nd, n), tq(ns, *), spill_f(nd, last + 1:*), &
                               spill_tq(ns, last + 1:*), step_overlap
    integer, parameter :: chunk = 64
    integer :: j, k, c, nc, k0, kend, ck(chunk)
    real(dp) :: cd2(chunk)
    real(dp) :: xi(nd), vi(nd), wi(ns), dx(nd), nvec(nd), dv(nd), u(nd), fi(nd), fvec(nd), &
                mvec(ns), ti(ns), d2, d, rs, ri, rj, delta, rate, fnear, rc2, overlap, kc, dc, &
                fn, half_period(nd), vroll(nd), mroll(ns), sk(nd), rk(nd), rstar

    half_period = minimum_image_bounds(p)
    if (with_history) then
      sk = 0.0_dp
      rk = 0.0_dp
      vroll = 0.0_dp
      rstar = 0.0_dp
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
        if (p%periodic) dx = dx - merge(p%period(1:nd), &
          merge(-p%period(1:nd), 0.0_dp, dx < -half_period), dx > half_period)
        d2 = sum(dx * dx)
        rs = ri + r(j)
        ck(nc + 1) = k
        cd2(nc + 1) = d2
        nc = nc + merge(1, 0, d2 < rs * rs)
      end do
      ! Two copies of the loop: the paper's law (paper_law) and the scene's history law
      ! (contact_law), so that the paper's path carries no history work.
      if (with_history) then
        call drop_open(k0, min(kend, k0 + chunk - 1))
        do c = 1, nc
          call touching_pair(ck(c), cd2(c))
        end do
      else
        do c = 1, nc               ! the paper's law, written out: it is inlined here
          k = ck(c)
          j = items(k)
          dx = x(:, j) - xi
          if (p%periodic) dx = dx - merge(p%period(1:nd), &
            merge(-p%period(1:nd), 0.0_dp, dx < -half_period), dx > half_period)
          d2 = cd2(c)
          rj = r(j)
          rs = ri + rj
          d = sqrt(d2)
          nvec = dx * (1.0_dp / d)
          delta = rs - d                                        ! delta > 0 in contact (eq. 9, sign corrected)
          overlap = max(overlap, delta * max(inv_r(i), inv_r(j)))
          dv = v(:, j) - vi
          rate = -sum(dv * nvec)                                ! d(delta)/dt
          u = 0.0_dp
          if (p%use_friction) then
            ! Tangential contact-point sliding velocity (eq. 14 corrected, docs/model.md,
            ! section 6): (v_j - r_j w_j x n) - (v_i + r_i w_i x n), minus its normal part
            ! -rate n; the spin terms are normal to n already.
            u = dv + rate * nvec
            if (p%rotations) u = u - spin_cross(rj * w(:, j) + wi, nvec)
          end if
          if (alike) then
            kc = k_alike
            dc = d_alike
          else
            kc = pair_k(k)
            dc = pair_d(k)
          end if
          call paper_law(nvec, delta, rate, kc, dc, p%friction, u, p%rotations, fvec, mvec, fn)
          fi = fi + fvec
          if (p%rotations .and. p%use_friction) ti = ti + ri * mvec  ! m = r^C x F_t on i and j
          if (j <= last) then
            f(:, j) = f(:, j) - fvec
            if (p%rotations .and. p%use_friction) tq(:, j) = tq(:, j) + rj * mvec
          else if (j <= nm) then          ! a held partner's reaction is never used
            spill_f(:, j) = spill_f(:, j) - fvec
            if (p%rotations .and. p%use_friction) spill_tq(:, j) = spill_tq(:, j) + rj * mvec
          end if
        end do
      end if
    end do
    if (p%use_nearfield) then
      do k = start(i), kend
        j = items(k)
        dx = x(:, j) - xi
        if (p%periodic) dx = dx - merge(p%period(1:nd), &
          merge(-p%period(1:nd), 0.0_dp, dx < -half_period), dx > half_period)
        d2 = sum(dx * dx)
        if (d2 < rc2) then
          d = sqrt(d2)
          fnear = nearfield_force(d, p%alpha1, p%beta1, p%alpha2, p%beta2) / d
          fi = fi + fnear * dx
          if (j <= last) then
            f(:, j) = f(:, j) - fnear * dx
          else if (j <= nm) then
            spill_f(:, j) = spill_f(:, j) - fnear * dx
          end if
        end if
      end do
    end if
    step_overlap = overlap
    f(:, i) = f(:, i) + fi
    if (p%rotations) tq(:, i) = tq(:, i) + ti

  contains

    !> The contact of the touching pair in slot k (squared distance d2) under the scene's
    !> history law, with its slot in slip and roll (the paper's law is written out in
    !> the loop above, where it is inlined).
    subroutine touching_pair(k, d2)
      integer, intent(in) :: k
      real(dp), intent(in) :: d2
      integer :: j
      real(dp) :: dx(nd), nvec(nd), dv(nd), u(nd), fvec(nd), mvec(ns), d, rj, rs, delta, &
                  rate, kc, dc
      j = items(k)
      dx = x(:, j) - xi
      if (p%periodic) dx = dx - merge(p%period(1:nd), &
        merge(-p%period(1:nd), 0.0_dp, dx < -half_period), dx > half_period)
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
      if (alike) then
        kc = k_alike
        dc = d_alike
      else
        kc = pair_k(k)
        dc = pair_d(k)
      end if
      sk = slip(:, k)
      if (p%use_rolling) then
        rk = roll(:, k)
        rstar = ri * rj / rs
        vroll = -rstar * spin_cross(w(:, i) - w(:, j), nvec)     ! r* (w_i - w_j) x (-n)
      end if
      call contact_law(p%pair_law, nvec, delta, rate, kc, dc, u, vroll, rstar, p%rotations, &
                       sk, rk, fvec, mvec, mroll)
      slip(:, k) = sk
      if (p%use_rolling) roll(:, k) = rk
      fi = fi + fvec
      if (p%rotations .and. p%use_friction) ti = ti + ri * mvec  ! m = r^C x F_t on i and j
      if (p%use_rolling) ti = ti + mroll              ! rolling: mroll on i, -mroll on j
      if (j <= last) then
        f(:, j) = f(:, j) - fvec
        if (p%rotations .and. p%use_friction) tq(:, j) = tq(:, j) + rj * mvec
        if (p%use_rolling) tq(:, j) = tq(:, j) - mroll
      else if (j <= nm) then            ! a held partner's reaction is never used
        spill_f(:, j) = spill_f(:, j) - fvec
        if (p%rotations .and. p%use_friction) spill_tq(:, j) = spill_tq(:, j) + rj * mvec
        if (p%use_rolling) spill_tq(:, j) = spill_tq(:, j) - mroll
      end if
    end subroutine touching_pair

    !> No history for the listed pairs of slots first..last that the gather pass did not
    !> find touching (ck(1:nc), in increasing order).
    subroutine drop_open(first, last)
      integer, intent(in) :: first, last
      integer :: m, c
      c = 1
      do m = first, last
        if (c <= nc) then
          if (ck(c) == m) then
            c = c + 1
            cycle
          end if
        end if
        slip(:, m) = 0.0_dp
        if (p%use_rolling) roll(:, m) = 0.0_dp
      end do
    end subroutine drop_open
