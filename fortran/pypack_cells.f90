!> Linked-cell grid (counting sort into CSR) and a half Verlet neighbour list.
!> The grid spans the particles' bounding box; positions outside it cannot occur.
!> The list holds each pair once (j > i) whose centre distance is below
!> max(r_i + r_j, cutoff) + skin; the caller rebuilds it when some particle has moved
!> more than skin / 2 since the last build, which keeps every contact in the list.
module pypack_cells
  use pypack_kinds, only: dp, status_ok, status_invalid_input
  implicit none (type, external)
  private
  public :: cell_grid, neighbour_list, grid_build, neighbour_list_build

  type :: cell_grid
    integer :: ncell(3) = 1               !< cells per axis (1 along unused axes)
    real(dp) :: origin(3) = 0.0_dp        !< lower corner, m
    real(dp) :: cell_size = 0.0_dp        !< edge length, m
    integer, allocatable :: start(:)      !< (ncells+1) CSR offsets into items
    integer, allocatable :: items(:)      !< (n) particle indices sorted by cell
    integer, allocatable :: cell_of(:)    !< (n) linear cell index of each particle, 0-based
  end type cell_grid

  type :: neighbour_list
    integer :: npairs = 0
    integer, allocatable :: start(:)      !< (n+1) CSR offsets into items
    integer, allocatable :: items(:)      !< partners j > i of particle i
  end type neighbour_list

contains

  !> Sort particles into cubic cells of edge >= min_size by counting sort.
  !> Cells are enlarged when the bounding box would need more than about 4 n cells,
  !> so that a stray particle cannot make the grid huge (larger cells stay correct).
  subroutine grid_build(grid, x, min_size, status)
    type(cell_grid), intent(inout) :: grid
    real(dp), intent(in) :: x(:, :)
    real(dp), intent(in) :: min_size
    integer, intent(out) :: status
    integer :: nd, n, i, k, c, ntotal
    real(dp) :: lo(3), hi(3), cs
    integer, allocatable :: fill(:)

    nd = size(x, 1)
    n = size(x, 2)
    status = status_ok
    if (min_size <= 0.0_dp .or. nd < 2 .or. nd > 3) then
      status = status_invalid_input
      return
    end if
    lo = 0.0_dp
    hi = 0.0_dp
    if (n > 0) then
      lo(1:nd) = minval(x, dim=2)
      hi(1:nd) = maxval(x, dim=2)
    end if
    cs = min_size
    ! Count cells in real arithmetic first: a stray particle far away must enlarge the
    ! cells, not overflow the integer cell counts.
    do while (product(aint((hi(1:nd) - lo(1:nd)) / cs) + 1.0_dp) > 4.0_dp * n + 64.0_dp)
      cs = cs * 1.25_dp
    end do
    grid%ncell = 1
    grid%ncell(1:nd) = int((hi(1:nd) - lo(1:nd)) / cs) + 1
    grid%cell_size = cs
    grid%origin = lo
    ntotal = product(grid%ncell)

    if (allocated(grid%start)) deallocate(grid%start)
    if (allocated(grid%items)) deallocate(grid%items)
    if (allocated(grid%cell_of)) deallocate(grid%cell_of)
    allocate(grid%start(ntotal + 1), grid%items(n), grid%cell_of(n), fill(ntotal))

    grid%start = 0
    do i = 1, n
      c = 0
      do k = nd, 1, -1
        c = c * grid%ncell(k) + min(grid%ncell(k) - 1, int((x(k, i) - lo(k)) / cs))
      end do
      grid%cell_of(i) = c
      grid%start(c + 2) = grid%start(c + 2) + 1
    end do
    grid%start(1) = 1
    do c = 2, ntotal + 1
      grid%start(c) = grid%start(c) + grid%start(c - 1)
    end do
    fill = grid%start(1:ntotal)
    do i = 1, n
      c = grid%cell_of(i) + 1
      grid%items(fill(c)) = i
      fill(c) = fill(c) + 1
    end do
  end subroutine grid_build

  !> Build the half neighbour list from the grid: pairs j > i with
  !> |x_j - x_i| < max(r_i + r_j, cutoff) + skin. The grid's cells must be at least
  !> max(2 r_max, cutoff) + skin wide.
  subroutine neighbour_list_build(nl, grid, x, r, cutoff, skin)
    type(neighbour_list), intent(inout) :: nl
    type(cell_grid), intent(in) :: grid
    real(dp), intent(in) :: x(:, :), r(:)
    real(dp), intent(in) :: cutoff, skin
    integer :: nd, n, i, j, k, c, cx(3), ox(3), o1, o2, o3, lo3(3), hi3(3), nb, cell, count
    real(dp) :: reach, d2
    integer, allocatable :: grown(:)

    nd = size(x, 1)
    n = size(x, 2)
    if (allocated(nl%start)) then
      if (size(nl%start) /= n + 1) deallocate(nl%start)
    end if
    if (.not. allocated(nl%start)) allocate(nl%start(n + 1))
    if (.not. allocated(nl%items)) allocate(nl%items(max(16, 8 * n)))

    lo3 = 0
    hi3 = 0
    lo3(1:nd) = -1
    hi3(1:nd) = 1
    count = 0
    cx = 0
    do i = 1, n
      nl%start(i) = count + 1
      c = grid%cell_of(i)
      do k = 1, nd
        cx(k) = mod(c, grid%ncell(k))
        c = c / grid%ncell(k)
      end do
      do o3 = lo3(3), hi3(3)
        do o2 = lo3(2), hi3(2)
          do o1 = lo3(1), hi3(1)
            ox = [o1, o2, o3]
            if (any(cx(1:nd) + ox(1:nd) < 0 .or. cx(1:nd) + ox(1:nd) >= grid%ncell(1:nd))) cycle
            cell = 0
            do k = nd, 1, -1
              cell = cell * grid%ncell(k) + cx(k) + ox(k)
            end do
            do nb = grid%start(cell + 1), grid%start(cell + 2) - 1
              j = grid%items(nb)
              if (j <= i) cycle
              reach = max(r(i) + r(j), cutoff) + skin
              d2 = sum((x(:, j) - x(:, i))**2)
              if (d2 >= reach * reach) cycle
              if (count == size(nl%items)) then
                allocate(grown(2 * size(nl%items)))
                grown(1:count) = nl%items(1:count)
                call move_alloc(grown, nl%items)
              end if
              count = count + 1
              nl%items(count) = j
            end do
          end do
        end do
      end do
    end do
    nl%start(n + 1) = count + 1
    nl%npairs = count
  end subroutine neighbour_list_build
end module pypack_cells
