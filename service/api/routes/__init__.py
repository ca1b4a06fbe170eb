"""One APIRouter per noun: health, cases, runs, studies, plan."""
