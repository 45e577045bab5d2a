# Stub of skyreg.batch (made by stubgen, typed by hand; test_stubs_and_docs.py keeps it true).
import os
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

from . import _skyreg

__all__ = ["run", "options", "frames", "read_results", "solve_frame", "summary_table"]

_Frames = Union[str, os.PathLike[str], Sequence[Union[str, os.PathLike[str], Mapping[str, Any]]]]

def options(chain_length: int = ..., seed_max_move_deg: float = ...,
            seed_pointing_tolerance_deg: float = ..., seed_focal_tolerance: float = ...,
            stars: bool = ..., threads: int = ..., jobs: int = ...,
            **solve: Any) -> _skyreg.BatchOptions: ...
def frames(frames_or_manifest: _Frames, chain_length: int = ...,
           shard: tuple[int, int] = ...) -> list[dict[str, Any]]: ...
def read_results(out: Union[str, os.PathLike[str]]) -> dict[str, dict[str, Any]]: ...
def solve_frame(frame: Mapping[str, Any], previous: Union[Mapping[str, Any], str, None],
                batch_options: _skyreg.BatchOptions, catalog_path: Optional[str] = ...) -> str: ...
def run(frames_or_manifest: _Frames, out: Union[str, os.PathLike[str]], client: Any = ...,
        name: Optional[str] = ..., shard: tuple[int, int] = ...,
        catalog: Union[str, os.PathLike[str], None] = ..., threads_per_task: int = ...,
        progress: Optional[Callable[[int, int, dict[str, Any]], Any]] = ...,
        **option_fields: Any) -> list[dict[str, Any]]: ...
def summary_table(lines: Iterable[Mapping[str, Any]]) -> str: ...
