"""Campaign routes: queue a grid of babbling runs, watch it, confirm plate moves, stop it."""

from fastapi import APIRouter, Request, status

from smasense.api.deps import Id, Writer
from smasense.api.schemas import CampaignCreate
from smasense.experiments.campaigns import Campaigns

router = APIRouter(prefix="/api/campaigns", tags=["campaigns"])


def _campaigns(request: Request) -> Campaigns:
    return request.app.state.campaigns


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def create(body: CampaignCreate, request: Request) -> dict:
    return _campaigns(request).create(body.plate_mm, body.T_max, body.params, limb=body.limb, side=body.side,
                                      plate_at_mm=body.plate_at_mm)


@router.get("")
def list_campaigns(request: Request) -> list[dict]:
    return _campaigns(request).list()


@router.get("/{campaign_id}")
def get(campaign_id: Id, request: Request) -> dict:
    return _campaigns(request).get(campaign_id).public()


@router.post("/{campaign_id}/confirm", dependencies=Writer)
def confirm(campaign_id: Id, request: Request) -> dict:
    return _campaigns(request).confirm(campaign_id)


@router.post("/{campaign_id}/stop", dependencies=Writer)
def stop(campaign_id: Id, request: Request) -> dict:
    return _campaigns(request).stop(campaign_id)
