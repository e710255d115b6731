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
  !> With p%nthreads > 1 the whole stage is one parallel region (docs/architecture.md,
  !> "The time loop on threads"): each thread owns a block of particles (thread_block),
  !> and a step costs two barriers, one after the forces and one after the update; the
  !> list build, the settled test and the progress call add theirs only on the steps that
  !> do them. With one thread the region is inactive and the arithmetic is the serial one.
  !> With a history law (p%history: Mindlin friction or rolling resistance) the contacts'
  !> histories come in as history_in (entries (i, j) of history_pairs: j > 0 a particle,
  !> j = -kind a wall, wall_kind's numbering; values: nd slip components, then nd roll
  !> components, slip of i relative to j) and go out the same way, for the contacts that
  !> hold one at the end, in history_out (nh_out entries; status_capacity if they do not
  !> fit). Without one the arrays are not read.
  subroutine settle(p, n, x, v, w, r, nsteps, check_every, progress, steps_done, nrebuilds, &
                    max_overlap, ke, ke_step, history_pairs, history_in, history_out_pairs, &
                    history_out, nh_out, status)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nsteps, check_every
    procedure(progress_callback) :: progress
    real(dp), intent(inout) :: x(nd, n), v(nd, n), w(:, :)
    real(dp), intent(in) :: r(n)
    integer, intent(out) :: steps_done, nrebuilds, status
    real(dp), intent(out) :: max_overlap
    real(dp), intent(out) :: ke(:)
    integer, intent(out) :: ke_step(:)
    integer, intent(in) :: history_pairs(:, :)
    real(dp), intent(in) :: history_in(:, :)
    integer, intent(out) :: history_out_pairs(:, :), nh_out
    real(dp), intent(out) :: history_out(:, :)

    real(dp), allocatable :: f(:, :), tq(:, :), mass(:), inv_m(:), inv_j(:), inv_r(:), xref(:, :)
    type(pair_table) :: pairs                       ! per listed pair: coefficients, history
    ! Contact histories (p%history only): per particle and wall kind, and the previous
    ! list's rows with their histories, from which a list build carries them over.
    real(dp), allocatable :: wall_slip(:, :, :), wall_roll(:, :, :)
    type(neighbour_list) :: old
    real(dp), allocatable :: old_slip(:, :), old_roll(:, :)
    type(cell_grid) :: grid
    type(neighbour_list) :: nl
    type(thread_block), allocatable :: blocks(:)    ! one per thread
    real(dp) :: reach, half_skin2, step_overlap, drift, total
    integer :: step, nke, next_sample, isample, nm, t, team, verdict
    logical :: checks_due
    integer, parameter :: ke_stop_every = 100
    integer, parameter :: go_on = 0, settled = 1, interrupted = 2   ! verdict of a check

    status = status_ok
    steps_done = 0
    nrebuilds = 0
    max_overlap = 0.0_dp
    ke = 0.0_dp
    ke_step = 0
    nh_out = 0
    nm = n - min(n, max(0, p%n_held))          ! moving particles: 1..nm
    if (n == 0 .or. nsteps <= 0 .or. nm == 0) then
      if (p%history) call pass_history_through()
      return
    end if

    allocate(mass(n), inv_m(n), inv_r(n), xref(nd, n), f(nd, n))
    f = 0.0_dp                                 ! entries nm+1..n are scratch, never read
    mass = p%density * (4.0_dp / 3.0_dp) * pi * r**3
    inv_m = 1.0_dp / mass
    inv_r = 1.0_dp / r
    if (p%rotations) then
      allocate(tq(ns, n), inv_j(n))
      tq = 0.0_dp
      inv_j = 1.0_dp / (0.4_dp * mass * r**2)     ! sphere: j = (2/5) m r^2 (docs/model.md, section 2)
    else
      allocate(tq(ns, 0), inv_j(0))
    end if
    allocate(blocks(max(1, p%nthreads)))
    call classify_pairs(p, n, r, mass, pairs)
    if (p%history) then
      allocate(wall_slip(nd, wall_kinds, n), wall_roll(nd, wall_kinds, merge(n, 0, p%use_rolling)))
      wall_slip = 0.0_dp
      if (p%use_rolling) wall_roll = 0.0_dp
      call import_history()
    else
      allocate(wall_slip(nd, 0, 0), wall_roll(nd, 0, 0))
    end if

    reach = max(2.0_dp * maxval(r), p%cutoff) + p%skin
    half_skin2 = (0.5_dp * p%skin)**2
    nke = size(ke)
    isample = 1
    next_sample = sample_step(1)
    verdict = go_on

    !$omp parallel if(p%nthreads > 1) num_threads(p%nthreads) default(shared) &
    !$omp private(step, t, team, step_overlap, drift, total, checks_due)
    t = 1
    team = 1
    !$ t = omp_get_thread_num() + 1
    !$ team = omp_get_num_threads()
    ! The first list build splits the rows evenly; each build then balances the blocks
    ! by their rows' listed pairs (split_by_work).
    blocks(t)%lo = int((int(t - 1, int64) * nm) / team) + 1
    blocks(t)%hi = int((int(t, int64) * nm) / team)
    blocks(t)%last = merge(n, blocks(t)%hi, t == team)
    call rebuild(t, team)
    if (status == status_ok) then
      do step = 1, nsteps
        call block_forces(p, n, nm, blocks(t), x, v, w, r, mass, inv_r, nl, pairs, &
                          wall_slip, wall_roll, f, tq)
        !$omp barrier
        step_overlap = maxval(blocks(1:team)%overlap)
        if (step_overlap > p%max_overlap) then
          !$omp masked
          max_overlap = max(max_overlap, step_overlap)
          status = status_overlap
          !$omp end masked
          exit
        end if
        call add_spills(t, f, tq)
        call advance(p, n, blocks(t)%lo, blocks(t)%hi, x, v, w, f, tq, inv_m, inv_j, xref, &
                     blocks(t)%drift, blocks(t)%total)
        !$omp barrier
        drift = maxval(blocks(1:team)%drift)
        total = sum(blocks(1:team)%total)
        !$omp masked
        max_overlap = max(max_overlap, step_overlap)
        steps_done = step
        !$omp end masked
        ! NaN does not survive max() reliably but always propagates through a sum.
        if (.not. (ieee_is_finite(drift) .and. ieee_is_finite(total))) then
          !$omp masked
          status = status_nonfinite
          !$omp end masked
          exit
        end if
        if (drift > half_skin2) then
          call rebuild(t, team)
          if (status /= status_ok) exit
        end if
        ! The samples read v, which no thread changes before the next step's barrier.
        !$omp masked
        if (step == next_sample) then
          ke(isample) = kinetic_energy(n, v, w, mass, r)
          ke_step(isample) = step
          isample = isample + 1
          next_sample = sample_step(isample)
        end if
        !$omp end masked
        checks_due = p%ke_stop > 0.0_dp .and. step >= p%ke_stop_from .and. &
                     mod(step, ke_stop_every) == 0
        if (check_every > 0) checks_due = checks_due .or. mod(step, max(1, check_every)) == 0
        if (checks_due) then
          !$omp masked
          verdict = check(step)
          !$omp end masked
          !$omp barrier
          if (verdict /= go_on) exit
        end if
      end do
    end if
    !$omp end parallel
    if (verdict == interrupted) status = status_interrupted
    if (p%periodic) call wrap_positions(p, 1, n, x)
    if (p%history .and. status == status_ok) call export_history()
    ! Always report the final state's energy in the last filled sample slot.
    if (nke > 0 .and. status == status_ok) then
      if (isample <= nke) then
        ke(isample) = kinetic_energy(n, v, w, mass, r)
        ke_step(isample) = steps_done
      end if
    end if

  contains

    !> The previous rows of the first list build: the incoming histories of pairs, as
    !> rows (i, j > i) with slip as i's relative to j (an entry (j, i) has its slip
    !> negated; roll is the same either way), and those of the wall contacts in place.
    !> Entries whose both particles are held are left out (they have no row).
    subroutine import_history()
      integer :: e, i, j, a, kind
      integer, allocatable :: fill(:)
      allocate(old%start(n + 1), fill(n))
      old%start = 0
      do e = 1, size(history_pairs, 2)
        i = history_pairs(1, e)
        j = history_pairs(2, e)
        if (j < 0) then
          kind = -j
          if (i <= nm) then
            wall_slip(:, kind, i) = history_in(1:nd, e)
            if (p%use_rolling) wall_roll(:, kind, i) = history_in(nd + 1:2 * nd, e)
          end if
        else if (min(i, j) <= nm) then
          old%start(min(i, j) + 1) = old%start(min(i, j) + 1) + 1
        end if
      end do
      old%start(1) = 1
      do i = 1, n
        old%start(i + 1) = old%start(i + 1) + old%start(i)
      end do
      old%npairs = old%start(n + 1) - 1
      allocate(old%items(max(1, old%npairs)), old_slip(nd, max(1, old%npairs)), &
               old_roll(nd, merge(max(1, old%npairs), 0, p%use_rolling)))
      fill = old%start(1:n)
      do e = 1, size(history_pairs, 2)
        i = history_pairs(1, e)
        j = history_pairs(2, e)
        if (j < 0 .or. min(i, j) > nm) cycle
        a = fill(min(i, j))
        fill(min(i, j)) = a + 1
        old%items(a) = max(i, j)
        old_slip(:, a) = merge(1.0_dp, -1.0_dp, i < j) * history_in(1:nd, e)
        if (p%use_rolling) old_roll(:, a) = history_in(nd + 1:2 * nd, e)
      end do
    end subroutine import_history

    !> The histories of the contacts that hold one (a non-zero slip or roll), pairs then
    !> walls, into history_out; status_capacity if they do not fit.
    subroutine export_history()
      integer :: i, k, kind
      do i = 1, nm
        do k = nl%start(i), nl%start(i + 1) - 1
          if (any(abs(pairs%slip(:, k)) > 0.0_dp)) then
            call put(i, nl%items(k), pairs%slip(:, k), k, .false.)
          else if (p%use_rolling) then
            if (any(abs(pairs%roll(:, k)) > 0.0_dp)) call put(i, nl%items(k), pairs%slip(:, k), &
                                                          k, .false.)
          end if
        end do
      end do
      do i = 1, nm
        do kind = 1, wall_kinds
          if (any(abs(wall_slip(:, kind, i)) > 0.0_dp)) then
            call put(i, -kind, wall_slip(:, kind, i), kind, .true.)
          else if (p%use_rolling) then
            if (any(abs(wall_roll(:, kind, i)) > 0.0_dp)) &
              call put(i, -kind, wall_slip(:, kind, i), kind, .true.)
          end if
        end do
      end do
      if (nh_out > size(history_out_pairs, 2)) status = status_capacity
    end subroutine export_history

    !> One outgoing entry (counted even where it does not fit).
    subroutine put(i, j, slip, slot, wall)
      integer, intent(in) :: i, j, slot
      real(dp), intent(in) :: slip(nd)
      logical, intent(in) :: wall
      nh_out = nh_out + 1
      if (nh_out > size(history_out_pairs, 2)) return
      history_out_pairs(:, nh_out) = [i, j]
      history_out(1:nd, nh_out) = slip
      history_out(nd + 1:2 * nd, nh_out) = 0.0_dp
      if (p%use_rolling) then
        if (wall) then
          history_out(nd + 1:2 * nd, nh_out) = wall_roll(:, slot, i)
        else
          history_out(nd + 1:2 * nd, nh_out) = pairs%roll(:, slot)
        end if
      end if
    end subroutine put

    !> A stage with nothing to run keeps the incoming histories as they are.
    subroutine pass_history_through()
      integer :: e
      nh_out = size(history_pairs, 2)
      if (nh_out > size(history_out_pairs, 2)) then
        status = status_capacity
        return
      end if
      do e = 1, nh_out
        history_out_pairs(:, e) = history_pairs(:, e)
        history_out(:, e) = history_in(:, e)
      end do
    end subroutine pass_history_through

    !> Give each listed pair of the rows first..last the history it had in the previous
    !> list (the same pair (i, j) of row i), or none: a pair that was not listed was not
    !> touching. Rows hold a few tens of partners, so a search per pair is cheap.
    subroutine carry_history(first, last)
      integer, intent(in) :: first, last
      integer :: i, k, m
      do i = first, last
        do k = nl%start(i), nl%start(i + 1) - 1
          pairs%slip(:, k) = 0.0_dp
          if (p%use_rolling) pairs%roll(:, k) = 0.0_dp
          do m = old%start(i), old%start(i + 1) - 1
            if (old%items(m) == nl%items(k)) then
              pairs%slip(:, k) = old_slip(:, m)
              if (p%use_rolling) pairs%roll(:, k) = old_roll(:, m)
              exit
            end if
          end do
        end do
      end do
    end subroutine carry_history

    !> Keep the current list's rows and histories as the previous ones of the next build.
    subroutine keep_history_rows()
      integer :: np
      np = nl%npairs
      old%start = nl%start
      if (size(old%items) < np) then
        deallocate(old%items, old_slip, old_roll)
        allocate(old%items(np), old_slip(nd, np), old_roll(nd, merge(np, 0, p%use_rolling)))
      end if
      old%items(1:np) = nl%items(1:np)
      old_slip(:, 1:np) = pairs%slip(:, 1:np)
      if (p%use_rolling) old_roll(:, 1:np) = pairs%roll(:, 1:np)
      old%npairs = np
    end subroutine keep_history_rows

    !> Steps after which the k-th of nke kinetic-energy samples is taken.
    pure integer function sample_step(k)
      integer, intent(in) :: k
      if (k > nke .or. nke == 0) then
        sample_step = -1
      else
        sample_step = int((int(k, 8) * nsteps) / nke)
      end if
    end function sample_step

    !> The checks of a step (on one thread): settled (slow, and no moving particle in
    !> flight: under gravity a particle at rest touches something; a low energy alone can
    !> be a bounce at its apex), then the caller's progress call (which can interrupt).
    integer function check(step)
      integer, intent(in) :: step
      check = go_on
      if (p%ke_stop > 0.0_dp .and. step >= p%ke_stop_from .and. &
          mod(step, ke_stop_every) == 0) then
        if (kinetic_energy(n, v, w, mass, r) < p%ke_stop * nm) then
          if (all_touching(p, n, nm, x, r, nl)) then
            check = settled
            return
          end if
        end if
      end if
      if (check_every > 0) then
        if (mod(step, check_every) == 0) then
          if (progress(int(step, c_int)) /= 0) check = interrupted
        end if
      end if
    end function check

    !> The neighbour list, law coefficients, wall lists and blocks, built by the whole
    !> team: each thread lists its rows into its own scratch, the rows are concatenated in
    !> thread order (the list is the serial one), and the blocks are balanced anew.
    !> Periodic axes: positions are wrapped into [0, period) here and at the end only;
    !> between list builds they move freely, and distances take the minimum image.
    subroutine rebuild(t, team)
      integer, intent(in) :: t, team
      integer :: lo, hi, offset, npairs
      if (p%periodic) then
        call wrap_positions(p, blocks(t)%lo, blocks(t)%last, x)
        !$omp barrier
      end if
      !$omp masked
      if (p%history .and. nrebuilds > 0) call keep_history_rows()
      call grid_build(grid, x, reach, status, p%period)
      if (allocated(nl%start)) then
        if (size(nl%start) /= n + 1) deallocate(nl%start)
      end if
      if (.not. allocated(nl%start)) allocate(nl%start(n + 1))
      if (.not. allocated(nl%items)) allocate(nl%items(max(16, 8 * n)))
      !$omp end masked
      !$omp barrier
      if (status /= status_ok) return
      lo = blocks(t)%lo
      hi = blocks(t)%hi
      blocks(t)%count = 0
      if (team == 1) then
        call neighbour_rows(grid, x, r, p%cutoff, p%skin, lo, hi, nl%start, nl%items, &
                            blocks(t)%count)
      else
        call neighbour_rows(grid, x, r, p%cutoff, p%skin, lo, hi, nl%start, blocks(t)%rows, &
                            blocks(t)%count)
      end if
      !$omp barrier
      !$omp masked
      npairs = sum(blocks(1:team)%count)
      if (size(nl%items) < npairs) then
        deallocate(nl%items)
        allocate(nl%items(npairs))
      end if
      nl%npairs = npairs
      nl%start(nm + 1:n + 1) = npairs + 1    ! held particles' rows are empty
      call reserve_pairs(p, pairs, npairs)
      !$omp end masked
      !$omp barrier
      if (team > 1) then
        offset = sum(blocks(1:t - 1)%count)
        nl%items(offset + 1:offset + blocks(t)%count) = blocks(t)%rows(1:blocks(t)%count)
        nl%start(lo:hi) = nl%start(lo:hi) + offset
        !$omp barrier
        !$omp masked
        call split_by_work(team)
        !$omp end masked
        !$omp barrier
      end if
      !$omp masked
      nrebuilds = nrebuilds + 1
      !$omp end masked
      call settle_block(t)
    end subroutine rebuild

    !> Blocks of contiguous moving particles with about equal work: a row costs its
    !> listed pairs plus row_weight pairs' worth (clearing, update, its own loads).
    subroutine split_by_work(team)
      integer, intent(in) :: team
      integer, parameter :: row_weight = 2
      integer :: s, a, b, mid
      real(dp) :: target, work
      ! Work of rows 1..i: nl%start(i + 1) - 1 listed pairs plus row_weight per row.
      work = real(nl%start(nm + 1) - 1, dp) + real(row_weight, dp) * nm
      a = 0
      do s = 1, team - 1
        target = real(s, dp) * work / team
        b = nm
        ! the smallest hi in [a, nm] whose rows 1..hi reach the target (work increases)
        do while (a < b)
          mid = (a + b) / 2
          if (real(nl%start(mid + 1) - 1, dp) + real(row_weight, dp) * mid >= target) then
            b = mid
          else
            a = mid + 1
          end if
        end do
        blocks(s)%hi = a
        blocks(s + 1)%lo = a + 1
      end do
      blocks(1)%lo = 1
      blocks(team)%hi = nm
      do s = 1, team
        blocks(s)%last = merge(n, blocks(s)%hi, s == team)
      end do
    end subroutine split_by_work

    !> A thread's share of a list build: its rows' law coefficients and the reach of its
    !> partners (which sizes its spill buffers), its moving particles near a wall, and
    !> their reference positions for the rebuild rule.
    subroutine settle_block(t)
      integer, intent(in) :: t
      integer :: far, top
      associate (b => blocks(t))
        call row_coefficients(p, n, nm, b%lo, b%hi, r, mass, nl, pairs, far)
        if (p%history) call carry_history(b%lo, b%hi)
        top = max(b%last, far)
        if (allocated(b%spill_f)) then
          ! (a zero-size buffer has bounds 1:0 whatever it was allocated with)
          if (size(b%spill_f, 2) /= top - b%last .or. (top > b%last .and. &
              lbound(b%spill_f, 2) /= b%last + 1)) deallocate(b%spill_f, b%spill_tq)
        end if
        if (.not. allocated(b%spill_f)) then
          allocate(b%spill_f(nd, b%last + 1:top))
          if (p%rotations) then
            allocate(b%spill_tq(ns, b%last + 1:top))
          else
            allocate(b%spill_tq(ns, 0))
          end if
        end if
        b%spill_hi = top
        call near_walls(p, n, b%lo, b%hi, x, r, b%walls)
        if (b%hi >= b%lo) xref(:, b%lo:b%hi) = x(:, b%lo:b%hi)
      end associate
    end subroutine settle_block

    !> Add to thread t's particles what the rows of earlier threads spilled onto them,
    !> in thread order.
    subroutine add_spills(t, f, tq)
      integer, intent(in) :: t
      real(dp), intent(inout) :: f(:, :), tq(:, :)
      integer :: s, j
      do s = 1, t - 1
        associate (b => blocks(s))
          do j = max(blocks(t)%lo, b%last + 1), min(blocks(t)%hi, b%spill_hi)
            f(:, j) = f(:, j) + b%spill_f(:, j)
          end do
          if (p%rotations) then
            do j = max(blocks(t)%lo, b%last + 1), min(blocks(t)%hi, b%spill_hi)
              tq(:, j) = tq(:, j) + b%spill_tq(:, j)
            end do
          end if
        end associate
      end do
    end subroutine add_spills
  end subroutine settle

  !> Room for the coefficients and histories of npairs listed pairs (no history without a
  !> history law; the contents are not kept).
  subroutine reserve_pairs(p, pairs, npairs)
    type(settle_params), intent(in) :: p
    type(pair_table), intent(inout) :: pairs
    integer, intent(in) :: npairs
    integer :: slots, held
    slots = merge(1, max(1, npairs), pairs%alike)    ! alike: one set of coefficients
    held = merge(max(1, npairs), 0, p%history)
    if (allocated(pairs%k)) then
      if (size(pairs%k) < slots .or. (pairs%alike .and. size(pairs%k) > 1)) &
        deallocate(pairs%k, pairs%d)
    end if
    if (.not. allocated(pairs%k)) allocate(pairs%k(slots), pairs%d(slots))
    if (allocated(pairs%slip)) then
      if (size(pairs%slip, 2) < held) deallocate(pairs%slip, pairs%roll)
    end if
    if (.not. allocated(pairs%slip)) then
      allocate(pairs%slip(nd, held), pairs%roll(nd, merge(held, 0, p%use_rolling)))
    end if
  end subroutine reserve_pairs

  !> Whether the n particles have one radius, and if so the coefficients of their pairs
  !> (row_coefficients' arithmetic with r_i = r_j), into pairs.
  subroutine classify_pairs(p, n, r, mass, pairs)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n
    real(dp), intent(in) :: r(n), mass(n)
    type(pair_table), intent(inout) :: pairs
    real(dp) :: rstar, mstar
    pairs%alike = .false.
    if (n == 0) return
    pairs%alike = minval(r) == maxval(r)
    if (.not. pairs%alike) return
    rstar = r(1) * r(1) / (r(1) + r(1))
    mstar = mass(1) * mass(1) / (mass(1) + mass(1))
    pairs%k_alike = hertz_stiffness(p%estar, rstar)
    pairs%d_alike = damping_coefficient(p%estar, rstar, mstar, p%damping)
  end subroutine classify_pairs

  !> A block's forces and moments (thread_block): gravity and drag on its moving
  !> particles lo..hi, its rows' pair contacts (partners above b%last into its spill
  !> buffers) and its wall contacts; b%overlap is the largest delta / min(r_i, r_j).
  !> wall_slip and wall_roll hold the wall contacts' histories (settle).
  subroutine block_forces(p, n, nm, b, x, v, w, r, mass, inv_r, nl, pairs, wall_slip, &
                          wall_roll, f, tq)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nm
    type(thread_block), intent(inout) :: b
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(:, :), r(n), mass(n), inv_r(n)
    type(neighbour_list), intent(in) :: nl
    type(pair_table), intent(inout) :: pairs
    real(dp), intent(inout) :: wall_slip(:, :, :), wall_roll(:, :, :)
    real(dp), intent(inout) :: f(:, :), tq(:, :)
    integer :: i
    real(dp) :: overlap

    if (size(b%spill_f) > 0) b%spill_f = 0.0_dp
    if (size(b%spill_tq) > 0) b%spill_tq = 0.0_dp
    if (p%use_drag) then
      do i = b%lo, b%hi
        f(:, i) = -p%drag * (v(:, i) - p%vfluid(1:nd))          ! drag -c (v - v_fluid)
      end do
    else
      f(:, b%lo:b%hi) = 0.0_dp
    end if
    f(nd, b%lo:b%hi) = f(nd, b%lo:b%hi) - mass(b%lo:b%hi) * p%gravity   ! jamming force, -z / -y
    if (p%rotations) tq(:, b%lo:b%hi) = 0.0_dp
    overlap = 0.0_dp
    if (p%history) then
      do i = b%lo, b%hi
        call history_row(p, i, n, nm, x, v, w, r, inv_r, nl%start, nl%items, pairs%alike, &
                         pairs%k_alike, pairs%d_alike, pairs%k, pairs%d, pairs%slip, &
                         pairs%roll, f, tq, b%last, b%spill_f, b%spill_tq, overlap)
      end do
    else
      do i = b%lo, b%hi
        call pair_row(p, i, n, nm, x, v, w, r, inv_r, nl%start, nl%items, pairs%alike, &
                      pairs%k_alike, pairs%d_alike, pairs%k, pairs%d, pairs%slip, pairs%roll, &
                      f, tq, b%last, b%spill_f, b%spill_tq, overlap)
      end do
    end if
    call wall_contacts(p, n, b%walls, x, v, w, r, mass, inv_r, wall_slip, wall_roll, f, tq, &
                       overlap)
    b%overlap = overlap
  end subroutine block_forces

  !> Total force and moment on every particle, on one thread: gravity, drag, pair
  !> contacts from the half list (Newton's third law), near-field pairs, walls (the
  !> particles listed in walls). step_overlap returns the largest delta / min(r_i, r_j)
  !> of this step. pairs holds the listed pairs' law coefficients (pair_coefficients) and
  !> contact states. Only the moving particles 1..nm get forces; entries nm+1..n of f
  !> and tq are scratch. (settle runs the same block_forces on each thread's block.)
  subroutine compute_forces(p, n, nm, x, v, w, r, mass, inv_r, nl, pairs, walls, f, tq, &
                            step_overlap)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nm
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(:, :), r(n), mass(n), inv_r(n)
    type(neighbour_list), intent(in) :: nl
    type(pair_table), intent(inout) :: pairs
    integer, intent(in) :: walls(:)
    real(dp), intent(inout) :: f(:, :), tq(:, :)
    real(dp), intent(out) :: step_overlap
    type(thread_block) :: b
    real(dp), allocatable :: wall_slip(:, :, :), wall_roll(:, :, :)
    b%lo = 1
    b%hi = nm
    b%last = n
    b%spill_hi = n
    allocate(b%spill_f(nd, n + 1:n), b%spill_tq(ns, n + 1:n))
    b%walls = walls
    ! fresh contacts: no wall history yet
    allocate(wall_slip(nd, merge(wall_kinds, 0, p%history), merge(n, 0, p%history)), &
             wall_roll(nd, merge(wall_kinds, 0, p%use_rolling), merge(n, 0, p%use_rolling)))
    if (p%history) wall_slip = 0.0_dp
    if (p%use_rolling) wall_roll = 0.0_dp
    call block_forces(p, n, nm, b, x, v, w, r, mass, inv_r, nl, pairs, wall_slip, wall_roll, &
                      f, tq)
    step_overlap = b%overlap
  end subroutine compute_forces

  !> Half of each axis' period (huge on open axes): the minimum image of a separation dx
  !> is dx - L where dx > L/2 and dx + L where dx < -L/2. One correction suffices, and
  !> costs no rounding call: positions are wrapped into [0, L) at every list build and
  !> move less than skin / 2 before the next, so |dx| < L + skin < 3 L / 2.
  pure function minimum_image_bounds(p) result(half_period)
    type(settle_params), intent(in) :: p
    real(dp) :: half_period(nd)
    half_period = huge(1.0_dp)
    where (p%period(1:nd) > 0.0_dp) half_period = 0.5_dp * p%period(1:nd)
  end function minimum_image_bounds

  !> Whether every moving particle 1..nm touches a particle (moving or held) or a wall.
  function all_touching(p, n, nm, x, r, nl) result(all_touch)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nm
    real(dp), intent(in) :: x(nd, n), r(n)
    type(neighbour_list), intent(in) :: nl
    logical :: all_touch
    logical, allocatable :: touch(:)
    integer :: i, j, k, axis
    real(dp) :: dx(nd), half_period(nd)

    allocate(touch(n))
    touch = .false.
    half_period = minimum_image_bounds(p)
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
        if (p%periodic) dx = dx - merge(p%period(1:nd), &
          merge(-p%period(1:nd), 0.0_dp, dx < -half_period), dx > half_period)
        if (sum(dx * dx) < (r(i) + r(j))**2) then
          touch(i) = .true.
          touch(j) = .true.
        end if
      end do
    end do
    all_touch = all(touch(1:nm))
  end function all_touching

  !> The moving particles first..last within r + skin of the floor or a lateral wall, in
  !> index order: between list builds no particle moves more than skin / 2 (the rebuild
  !> rule), so no other can touch a wall before the next build. Walls cost O(those), not
  !> O(n).
  subroutine near_walls(p, n, first, last, x, r, walls)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, first, last
    real(dp), intent(in) :: x(nd, n), r(n)
    integer, allocatable, intent(inout) :: walls(:)
    integer, allocatable :: found(:)
    integer :: i, axis, count
    real(dp) :: reach
    logical :: near

    allocate(found(max(0, last - first + 1)))
    count = 0
    do i = first, last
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

  !> Wrap the periodic coordinates of particles first..last into [0, period).
  subroutine wrap_positions(p, first, last, x)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: first, last
    real(dp), intent(inout) :: x(:, :)
    integer :: axis
    if (last < first) return
    do axis = 1, nd - 1
      if (p%period(axis) > 0.0_dp) x(axis, first:last) = modulo(x(axis, first:last), p%period(axis))
    end do
  end subroutine wrap_positions

  !> Rigid walls: the floor x_nd = 0, no lid, and either the planes x_k = 0 and
  !> x_k = box(k) on each lateral axis that is not periodic, or (cylinder) the curved
  !> wall at distance R from the vertical axis through x = y = 0. The pair's law
  !> (contact_law) with r* = r_i, m* = m_i, the wall's E*, G* and friction, and the wall
  !> at rest with no spin (docs/model.md, section 2). Each wall kind (wall_kind) keeps
  !> its contact's history in wall_slip(:, kind, i) and wall_roll(:, kind, i); a
  !> contact that opens drops it.
  subroutine wall_contacts(p, n, walls, x, v, w, r, mass, inv_r, wall_slip, wall_roll, f, tq, &
                           step_overlap)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, walls(:)
    real(dp), intent(in) :: x(nd, n), v(nd, n), w(:, :), r(n), mass(n), inv_r(n)
    real(dp), intent(inout) :: wall_slip(:, :, :), wall_roll(:, :, :)
    real(dp), intent(inout) :: f(:, :), tq(:, :), step_overlap
    integer :: i, k, axis
    real(dp) :: normal(nd), rho
    do k = 1, size(walls)             ! the moving particles near a wall, in index order
      i = walls(k)
      if (x(nd, i) < r(i)) then
        call wall_contact(floor_kind, unit_normal(nd, -1.0_dp), r(i) - x(nd, i))
      else if (p%history) then
        call forget(floor_kind)
      end if
      if (p%cylinder) then
        rho = sqrt(sum(x(1:nd - 1, i)**2))
        if (rho > p%cylinder_radius - r(i) .and. rho > 0.0_dp) then
          normal = 0.0_dp
          normal(1:nd - 1) = x(1:nd - 1, i) / rho              ! outward, towards the wall
          call wall_contact(cylinder_kind, normal, rho + r(i) - p%cylinder_radius)
        else if (p%history) then
          call forget(cylinder_kind)
        end if
        cycle
      end if
      do axis = 1, nd - 1
        if (p%period(axis) > 0.0_dp) cycle
        if (x(axis, i) < r(i)) then
          call wall_contact(2 * axis, unit_normal(axis, -1.0_dp), r(i) - x(axis, i))
        else if (p%history) then
          call forget(2 * axis)
        end if
        if (x(axis, i) > p%box(axis) - r(i)) then
          call wall_contact(2 * axis + 1, unit_normal(axis, 1.0_dp), &
                            x(axis, i) + r(i) - p%box(axis))
        else if (p%history) then
          call forget(2 * axis + 1)
        end if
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

    !> Particle i does not touch wall kind `kind`: no history there.
    subroutine forget(kind)
      integer, intent(in) :: kind
      wall_slip(:, kind, i) = 0.0_dp
      if (p%use_rolling) wall_roll(:, kind, i) = 0.0_dp
    end subroutine forget

    !> Contact of particle i with a wall whose unit normal points from the particle to
    !> the wall, overlapping it by delta.
    subroutine wall_contact(kind, wall_normal, delta)
      integer, intent(in) :: kind
      real(dp), intent(in) :: wall_normal(nd), delta
      real(dp) :: fvec(nd), mvec(ns), mroll(ns), dv(nd), u(nd), vroll(nd), rate, slip(nd), &
                  roll(nd), k, d, fn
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
      vroll = 0.0_dp
      slip = 0.0_dp
      roll = 0.0_dp
      if (p%use_rolling) then
        vroll = -r(i) * spin_cross(w(:, i), wall_normal)        ! r* (w_i - 0) x (-n), r* = r_i
        roll = wall_roll(:, kind, i)
      end if
      k = hertz_stiffness(p%estar_wall, r(i))
      d = damping_coefficient(p%estar_wall, r(i), mass(i), p%damping)
      if (p%history) then
        slip = wall_slip(:, kind, i)
        call contact_law(p%wall_law, wall_normal, delta, rate, k, d, u, vroll, r(i), &
                         p%rotations, slip, roll, fvec, mvec, mroll)
        wall_slip(:, kind, i) = slip
        if (p%use_rolling) wall_roll(:, kind, i) = roll
      else
        call paper_law(wall_normal, delta, rate, k, d, p%wall_friction, u, p%rotations, fvec, &
                       mvec, fn)
      end if
      f(:, i) = f(:, i) + fvec
      if (p%rotations) tq(:, i) = tq(:, i) + r(i) * mvec
      if (p%use_rolling) tq(:, i) = tq(:, i) + mroll
    end subroutine wall_contact
  end subroutine wall_contacts

  !> The paper's law of one contact (docs/model.md, section 2), composed of
  !> pypack_contact's sub-models: normal_force (Hertz with damping, clamped) and the
  !> sliding friction with its moment. Force fvec on i and, with moments, mvec = n x F_t
  !> (else 0), of a contact with unit normal nvec from i to j, overlap delta > 0 (eq. 9
  !> with its sign corrected, docs/model.md, section 6) and rate ddelta/dt, Hertz stiffness
  !> k (hertz_stiffness), damping coefficient d (damping_coefficient), friction
  !> coefficient mu and the contact points' tangential sliding velocity u (read only when
  !> mu > 0); fn is F_n. The force on j is -fvec, for a wall nothing; the moments are
  !> r_i mvec on i and r_j mvec on j (eq. 15). No friction while F_n = 0.
  pure subroutine paper_law(nvec, delta, rate, k, d, mu, u, moments, fvec, mvec, fn)
    real(dp), intent(in) :: nvec(nd), delta, rate, k, d, mu, u(nd)
    logical, intent(in) :: moments
    real(dp), intent(out) :: fvec(nd), mvec(ns), fn
    real(dp) :: ft(nd)
    logical :: sliding
    fn = normal_force(k, d, delta, rate)
    fvec = -fn * nvec
    mvec = 0.0_dp
    if (mu > 0.0_dp .and. fn > 0.0_dp) then
      call sliding_friction(nd, mu, fn, u, ft, sliding)
      if (sliding) then
        fvec = fvec + ft
        if (moments) call friction_moment(nd, nvec, ft, mvec)
      end if
    end if
  end subroutine paper_law

  !> The law of one contact with the scene's tangential and rolling sub-models (law,
  !> docs/model.md, section 2): paper_law's arguments, and with the Mindlin spring and
  !> the rolling resistance the contact's history slip and roll (mindlin_friction,
  !> sds_rolling), the rolling velocity vroll and r*; mroll is the rolling moment on i
  !> (-mroll on j). The Mindlin spring and the rolling resistance are capped at mu F_n.
  pure subroutine contact_law(law, nvec, delta, rate, k, d, u, vroll, rstar, moments, slip, &
                              roll, fvec, mvec, mroll)
    type(contact_model), intent(in) :: law
    real(dp), intent(in) :: nvec(nd), delta, rate, k, d, u(nd), vroll(nd), rstar
    logical, intent(in) :: moments
    real(dp), intent(inout) :: slip(nd), roll(nd)
    real(dp), intent(out) :: fvec(nd), mvec(ns), mroll(ns)
    real(dp) :: fn, ft(nd), fr(nd)
    if (law%tangential == tangential_sliding) then
      call paper_law(nvec, delta, rate, k, d, law%mu, u, moments, fvec, mvec, fn)
    else
      fn = normal_force(k, d, delta, rate)
      fvec = -fn * nvec
      mvec = 0.0_dp
      if (law%mu > 0.0_dp) then
        ! k_t = 8 G* a, a = sqrt(delta r*) (Hertz), = kt_ratio k sqrt(delta); the
        ! tangential damping is x_gamma,t times the normal one, d delta^(1/4).
        call mindlin_friction(nd, nvec, law%kt_ratio * k * sqrt(delta), &
                              law%damping_t * d * sqrt(sqrt(delta)), law%mu * fn, u, &
                              law%dt, slip, ft)
        fvec = fvec + ft
        if (moments) call friction_moment(nd, nvec, ft, mvec)
      end if
    end if
    mroll = 0.0_dp
    if (law%rolling == rolling_sds .and. law%mu_roll > 0.0_dp) then
      call sds_rolling(nd, nvec, law%k_roll, law%gamma_roll, law%mu_roll * fn, vroll, &
                       law%dt, roll, fr)
      call friction_moment(nd, nvec, fr, mroll)
      mroll = -rstar * mroll
    end if
  end subroutine contact_law

  !> Law coefficients of every listed pair, computed once per list build: Hertz stiffness
  !> k = (4/3) E* sqrt(r*) (paper eq. 7, corrected: docs/model.md, section 6) and
  !> Wellmann-Wriggers damping d = 2 xi sqrt(2 sqrt(r*) E* m*) (eq. 10), with r* and m* of
  !> eqs. 8 and 11. The contacts are fresh: no history.
  subroutine pair_coefficients(p, n, r, mass, nl, pairs)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n
    real(dp), intent(in) :: r(n), mass(n)
    type(neighbour_list), intent(in) :: nl
    type(pair_table), intent(inout) :: pairs
    integer :: far
    call classify_pairs(p, n, r, mass, pairs)
    call reserve_pairs(p, pairs, nl%npairs)
    call row_coefficients(p, n, n, 1, n, r, mass, nl, pairs, far)
    if (size(pairs%slip) > 0) pairs%slip = 0.0_dp
    if (size(pairs%roll) > 0) pairs%roll = 0.0_dp
  end subroutine pair_coefficients

  !> pair_coefficients of the rows first..last (pairs holds room for them); far is the
  !> largest index among those rows' moving partners, 1..nm (0 if none).
  subroutine row_coefficients(p, n, nm, first, last, r, mass, nl, pairs, far)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, nm, first, last
    real(dp), intent(in) :: r(n), mass(n)
    type(neighbour_list), intent(in) :: nl
    type(pair_table), intent(inout) :: pairs
    integer, intent(out) :: far
    integer :: i, j, k
    real(dp) :: rstar, mstar
    far = 0
    if (pairs%alike) then
      do i = first, last
        do k = nl%start(i), nl%start(i + 1) - 1
          if (nl%items(k) <= nm) far = max(far, nl%items(k))
        end do
      end do
      return
    end if
    do i = first, last
      do k = nl%start(i), nl%start(i + 1) - 1
        j = nl%items(k)
        if (j <= nm) far = max(far, j)
        rstar = r(i) * r(j) / (r(i) + r(j))
        mstar = mass(i) * mass(j) / (mass(i) + mass(j))
        pairs%k(k) = hertz_stiffness(p%estar, rstar)
        pairs%d(k) = damping_coefficient(p%estar, rstar, mstar, p%damping)
      end do
    end do
  end subroutine row_coefficients

  !> Forces of the pairs (i, j > i) in particle i's neighbour row: the contact law
  !> (contact_law: Hertz with damping, coefficients from pair_coefficients, sliding
  !> friction and its moments, or the Mindlin spring and rolling resistance with the
  !> pair's history slot k in slip and roll) on each touching pair, and the
  !> near-field force within its cut-off. The Fortran unit tests check both against
  !> hand-computed forces.
  !> Two passes over the row, in chunks: a branch-free pass gathers the listed pairs that
  !> touch, then the contact law runs on those only (half of a row's pairs are within
  !> the skin but not touching); the near-field pass runs only when the scene has one.
  !> Explicit-shape dummies (w and tq assumed-size: untouched with rotations off) let
  !> the compiler address them with unit stride.
  !> A partner j <= last gets its reaction in f and tq; a moving one above last (a later
  !> thread's, see thread_block) in spill_f and spill_tq; a held one above last none (held
  !> particles do not move: their forces are never read).
  !> A listed pair that does not touch drops its history (p%history only).
  subroutine pair_row(p, i, n, nm, x, v, w, r, inv_r, start, items, alike, k_alike, d_alike, &
                      pair_k, pair_d, slip, roll, f, tq, last, spill_f, spill_tq, step_overlap)
    logical, parameter :: with_history = .false.
    include 'pypack_pair_row.inc'
  end subroutine pair_row

  !> pair_row under a history law (p%history): the touching pairs through contact_law with
  !> their slots of slip and roll.
  subroutine history_row(p, i, n, nm, x, v, w, r, inv_r, start, items, alike, k_alike, &
                         d_alike, pair_k, pair_d, slip, roll, f, tq, last, spill_f, spill_tq, &
                         step_overlap)
    logical, parameter :: with_history = .true.
    include 'pypack_pair_row.inc'
  end subroutine history_row

  !> One theta = 0 step (docs/model.md, section 3) of the particles first..last (moving
  !> ones). Algorithm 2 advances x with v(t+dt); forward Euler with v(t). drift is the
  !> largest squared displacement since the last list build and total the sum of them
  !> (NaN or Inf once the state is no longer finite).
  subroutine advance(p, n, first, last, x, v, w, f, tq, inv_m, inv_j, xref, drift, total)
    type(settle_params), intent(in) :: p
    integer, intent(in) :: n, first, last
    real(dp), intent(inout) :: x(nd, n), v(nd, n), w(:, :)
    real(dp), intent(in) :: f(nd, n), tq(:, :), inv_m(n), inv_j(:), xref(nd, n)
    real(dp), intent(out) :: drift, total
    integer :: i
    real(dp) :: dt, d2

    dt = p%dt
    drift = 0.0_dp
    total = 0.0_dp
    if (p%integrator == integrator_algorithm2) then
      do i = first, last
        v(:, i) = v(:, i) + (dt * inv_m(i)) * f(:, i)
        x(:, i) = x(:, i) + dt * v(:, i)
        d2 = sum((x(:, i) - xref(:, i))**2)
        drift = max(drift, d2)
        total = total + d2
      end do
    else
      do i = first, last
        x(:, i) = x(:, i) + dt * v(:, i)
        v(:, i) = v(:, i) + (dt * inv_m(i)) * f(:, i)
        d2 = sum((x(:, i) - xref(:, i))**2)
        drift = max(drift, d2)
        total = total + d2
      end do
    end if
    if (p%rotations) then
      do i = first, last
        w(:, i) = w(:, i) + (dt * inv_j(i)) * tq(:, i)
      end do
    end if
  end subroutine advance

  !> Translational plus rotational kinetic energy, J (j = (2/5) m r^2).
  pure function kinetic_energy(n, v, w, mass, r) result(energy)
    integer, intent(in) :: n
    real(dp), intent(in) :: v(nd, n), w(:, :), mass(n), r(n)
    real(dp) :: energy
    energy = 0.5_dp * sum(mass * sum(v**2, dim=1))
    if (size(w, 2) == n) energy = energy + 0.2_dp * sum(mass * r**2 * sum(w**2, dim=1))
  end function kinetic_energy
