"""``GET /v1/profiles``: the named robot and motor profiles a plan request may use."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import ProfilesDep
from app.schemas.profiles import ProfileList
from app.services.profiles import profiles_info

router = APIRouter(tags=["model"])


@router.get("/v1/profiles", operation_id="list_profiles", response_model=ProfileList)
async def list_profiles(profiles: ProfilesDep) -> ProfileList:
    """The profiles a plan request may name in ``profile`` (``default`` and those of the
    service's ``SRM_PROFILES_DIR``): each one's robot and motor parameters in force with
    units, the parameters it changes, and its default limits."""
    return ProfileList.model_validate(profiles_info(profiles))
